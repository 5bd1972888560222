"""Run a planner (or any observation -> action callable) on CrowdGeo and aggregate the metrics."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from crowdnav_geo.envs.metrics import aggregate_episodes

Policy = Callable[[Any], Any]


def run_episode(
    env: gym.Env[Any, Any],
    policy: Policy,
    seed: int | None = None,
    *,
    frames: list[np.ndarray] | None = None,
) -> dict[str, Any]:
    """Run one episode and return its ``info["episode_metrics"]`` summary.

    Args:
        env: A CrowdGeo environment (render_mode ``rgb_array`` if ``frames`` is given).
        policy: Maps an observation to an action (e.g. ``PredictivePlanner().act``).
        seed: Seed of the episode's reset.
        frames: If given, every rendered frame (``uint8 [H, W, 3]``) is appended to it.
    """
    observation, _ = env.reset(seed=seed)
    if frames is not None:
        frames.append(env.render())  # type: ignore[arg-type]
    while True:
        observation, _, terminated, truncated, info = env.step(policy(observation))
        if frames is not None:
            frames.append(env.render())  # type: ignore[arg-type]
        if terminated or truncated:
            return dict(info["episode_metrics"])


def evaluate_planner(
    env: gym.Env[Any, Any], policy: Policy, episodes: int, seed: int = 0
) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """Run ``episodes`` episodes with seeds ``seed, seed + 1, ...``.

    Returns:
        The CrowdNav-style aggregate (see :func:`aggregate_episodes`) and the per-episode summaries.
    """
    summaries = [run_episode(env, policy, seed + i) for i in range(episodes)]
    return aggregate_episodes(summaries), summaries
