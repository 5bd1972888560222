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


def compare_forecasters(
    env_id: str,
    forecasters: list[str],
    planner: str = "predictive",
    *,
    episodes: int = 3,
    seed: int = 0,
    config: dict[str, Any] | None = None,
    gif: str | None = None,
) -> dict[str, dict[str, float]]:
    """Run a planner with each forecaster in the loop; optionally save a GIF of the first episode.

    Args:
        env_id: Registered CrowdGeo id.
        forecasters: Forecaster names (``gnn``, ``constant_velocity``, ``oracle``, ``none``, ...).
        planner: A name in :data:`crowdnav_geo.policies.PLANNERS`.
        episodes: Episodes per forecaster, seeds ``seed, seed + 1, ...``.
        seed: First seed.
        config: EnvConfig overrides applied to every run (``forecast.name`` is set per row).
        gif: Path of a GIF of the first forecaster's first episode (None: no rendering).

    Returns:
        ``"<planner> + <forecaster>"`` -> aggregated metrics (see :func:`aggregate_episodes`).
    """
    from crowdnav_geo.policies.predictive_planner import make_planner
    from crowdnav_geo.rendering import save_gif

    rows: dict[str, dict[str, float]] = {}
    for index, name in enumerate(forecasters):
        overrides = dict(config or {})
        overrides["forecast"] = {**overrides.get("forecast", {}), "name": name}
        render = gif is not None and index == 0
        env = gym.make(env_id, config=overrides, render_mode="rgb_array" if render else None)
        policy = make_planner(planner).act
        summaries = []
        for episode in range(episodes):
            frames: list[np.ndarray] | None = [] if render and episode == 0 else None
            summaries.append(run_episode(env, policy, seed=seed + episode, frames=frames))
            if frames and gif is not None:
                save_gif(gif, frames, fps=int(env.metadata.get("render_fps", 10)))
        env.close()
        rows[f"{planner} + {name}"] = aggregate_episodes(summaries)
    return rows
