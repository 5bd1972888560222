"""Named reward terms; the reward is ``sum(weight[name] * term[name])`` (see ``RewardConfig``)."""

from __future__ import annotations

import numpy as np

from crowdnav_geo.envs.config import RewardConfig
from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.reward_numba import load_intrusion_kernel
from crowdnav_geo.envs.state import CrowdState

REWARD_TERMS = ("success", "collision", "discomfort", "progress", "intrusion", "time")
#: Forecast dtypes the compiled intrusion term takes (the learned forecasters' float32, float64).
_KERNEL_MEANS = (np.dtype(np.float32), np.dtype(np.float64))


def intrusion_term(state: CrowdState, forecast: HumanForecast) -> float:
    """CrowdNav++'s prediction penalty: ``-2^-(k+1)`` for the earliest intruded forecast step k.

    The robot's current position intrudes a forecast at step k (k = 0 is 0.4 s ahead) when it lies
    within the robot radius plus the human radius of that human's predicted mean.

    Returns:
        0.0 without intrusion, else a value in [-0.5, 0).
    """
    if not np.count_nonzero(forecast.mask):  # any(), minus its overhead
        return 0.0
    kernel = load_intrusion_kernel()
    mean, radii = forecast.mean, state.human_radii
    if kernel is not None and mean.dtype in _KERNEL_MEANS and radii.dtype == np.float64:
        x, y = state.robot_position
        step = kernel(mean, forecast.mask, radii, float(state.robot_radius), float(x), float(y))
        return 0.0 if step < 0 else -(0.5 ** (step + 1))
    return numpy_intrusion_term(state, forecast)


def numpy_intrusion_term(state: CrowdState, forecast: HumanForecast) -> float:
    """:func:`intrusion_term` in whole-array numpy passes (the compiled kernel's model)."""
    offsets = forecast.mean - state.robot_position  # [12, H, 2]; masked slots are far away below
    limit = np.where(forecast.mask, state.human_radii + state.robot_radius, -1.0)
    inside = np.einsum("khi,khi->kh", offsets, offsets) < limit * np.abs(limit)  # [12, H]
    per_step = inside.any(axis=1)
    if not per_step.any():
        return 0.0
    return -(0.5 ** (int(np.argmax(per_step)) + 1))


def reward_terms(
    state: CrowdState,
    previous_goal_distance: float,
    forecast: HumanForecast,
    *,
    success: bool,
    collision: bool,
    dt: float,
    config: RewardConfig,
) -> dict[str, float]:
    """The raw value of every term in :data:`REWARD_TERMS` for one step."""
    clearance = state.min_clearance
    threshold = config.discomfort_distance
    discomfort = -(threshold - clearance) * dt if clearance < threshold and not collision else 0.0
    return {
        "success": 1.0 if success else 0.0,
        "collision": -1.0 if collision else 0.0,
        "discomfort": float(discomfort),
        "progress": previous_goal_distance - state.goal_distance,
        "intrusion": intrusion_term(state, forecast),
        "time": -1.0,
    }


def reward_weights(config: RewardConfig) -> dict[str, float]:
    """The weight of every term in :data:`REWARD_TERMS`, read once (per episode, say)."""
    return {name: float(getattr(config, name)) for name in REWARD_TERMS}


def total_reward(terms: dict[str, float], config: RewardConfig | dict[str, float]) -> float:
    """``sum(weight * term)``, in the order of ``terms``.

    Args:
        terms: Raw terms, as :func:`reward_terms` returns them.
        config: The weights: a reward config, or :func:`reward_weights` of one (cheaper).
    """
    weights = config if isinstance(config, dict) else reward_weights(config)
    total = 0.0
    for name, value in terms.items():
        total += weights[name] * value
    return float(total)
