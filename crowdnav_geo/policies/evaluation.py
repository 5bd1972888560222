"""Run a planner (or any observation -> action callable) on CrowdGeo and aggregate the metrics.

:func:`evaluate_policy` is the one evaluation entry point behind ``crowdgeo policy evaluate``: it
takes a planner name, a planner, an agent folder or any callable, runs the env id's fixed test
set and reports the CrowdNav-style aggregate with 95 % Wilson intervals on the rates.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

from crowdnav_geo.envs.metrics import aggregate_episodes, json_ready, wilson_interval
from crowdnav_geo.errors import ConfigError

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
        policy: Maps an observation to an action (e.g. a planner or ``PredictivePlanner().act``);
            a ``reset()`` method of it (or of the object a bound method belongs to) is called
            after the env's reset.
        seed: Seed of the episode's reset.
        frames: If given, every rendered frame (``uint8 [H, W, 3]``) is appended to it.
    """
    observation, _ = env.reset(seed=seed)
    reset = getattr(policy, "reset", None) or getattr(
        getattr(policy, "__self__", None), "reset", None
    )
    if callable(reset):
        reset()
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


def agent_demo(
    agent: str,
    env_id: str | None,
    episodes: int,
    seed: int,
    config: Mapping[str, Any] | None = None,
    gif: str | None = None,
) -> tuple[str, dict[str, dict[str, float]]]:
    """Run a trained agent for ``episodes`` episodes; optionally save the first as a GIF.

    Args:
        agent: Agent name under ``agents/`` or its folder.
        env_id: Env id (None: the card's).
        episodes: Episodes, seeds ``seed, seed + 1, ...``.
        seed: First seed.
        config: EnvConfig overrides on top of the card's.
        gif: Path of a GIF of the first episode (None: no rendering).

    Returns:
        ``(env_id, {agent name: aggregated metrics})``.

    Raises:
        ConfigError: No such agent. CheckpointError: a corrupt or mismatching one.
    """
    from crowdnav_geo.policies.training import agent_policy, find_agent, read_card
    from crowdnav_geo.rendering import save_gif

    folder = find_agent(agent)
    if folder is None:
        raise ConfigError(f"no agent {agent!r}: not a folder, nor a name under agents/")
    env_id = env_id or str(read_card(folder)["env_id"])
    act, card = agent_policy(folder, env_id, config)
    overrides = {**card.get("config", {}), **dict(config or {})}
    env = gym.make(env_id, config=overrides, render_mode="rgb_array" if gif else None)
    summaries = []
    for episode in range(episodes):
        frames: list[np.ndarray] | None = [] if gif and episode == 0 else None
        summaries.append(run_episode(env, act, seed=seed + episode, frames=frames))
        if frames and gif is not None:
            save_gif(gif, frames, fps=int(env.metadata.get("render_fps", 10)))
    env.close()
    return env_id, {folder.name: aggregate_episodes(summaries)}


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
        planner: A name in :func:`crowdnav_geo.policies.available_planners`.
        episodes: Episodes per forecaster, seeds ``seed, seed + 1, ...``.
        seed: First seed.
        config: EnvConfig overrides applied to every run (``forecast.name`` is set per row).
        gif: Path of a GIF of the first forecaster's first episode (None: no rendering).

    Returns:
        ``"<planner> + <forecaster>"`` -> aggregated metrics (see :func:`aggregate_episodes`).
    """
    from crowdnav_geo.policies.planners import make_planner
    from crowdnav_geo.rendering import save_gif

    rows: dict[str, dict[str, float]] = {}
    for index, name in enumerate(forecasters):
        overrides = dict(config or {})
        overrides["forecast"] = {**overrides.get("forecast", {}), "name": name}
        render = gif is not None and index == 0
        env = gym.make(env_id, config=overrides, render_mode="rgb_array" if render else None)
        policy = make_planner(planner)
        summaries = []
        for episode in range(episodes):
            frames: list[np.ndarray] | None = [] if render and episode == 0 else None
            summaries.append(run_episode(env, policy, seed=seed + episode, frames=frames))
            if frames and gif is not None:
                save_gif(gif, frames, fps=int(env.metadata.get("render_fps", 10)))
        env.close()
        rows[f"{planner} + {name}"] = aggregate_episodes(summaries)
    return rows


#: rate keys of :func:`aggregate_episodes` that get a Wilson interval
RATE_KEYS = ("success_rate", "collision_rate", "timeout_rate")


def with_intervals(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """``metrics`` plus ``<rate>_ci = [low, high]`` for success, collision and timeout."""
    out = dict(metrics)
    n = int(metrics["episodes"])
    for key in RATE_KEYS:
        low, high = wilson_interval(round(float(metrics[key]) * n), n)
        out[key.replace("_rate", "_ci")] = [low, high]
    return out


def first_test_seed(env_id: str, seed: int | None) -> int:
    """First episode seed: ``seed``, else the id's fixed test set's (see ``TEST_SEEDS``), else 0."""
    from crowdnav_geo.registration import TEST_SEEDS

    if seed is not None:
        return seed
    return TEST_SEEDS.get(env_id, (0, 0))[0]


class ResolvedPolicy(NamedTuple):
    """What :func:`resolve_policy` makes of a policy argument.

    Attributes:
        act: ``observation -> action``.
        label: Its name in tables (a planner's name, an agent folder's name).
        config: The env config to run it with (an agent's card's, updated by the overrides).
        training_seed: An agent's training seed from its card; None for planners and callables.
    """

    act: Policy
    label: str
    config: dict[str, Any]
    training_seed: int | None = None


def resolve_policy(policy: Any, env_id: str, config: Mapping[str, Any]) -> ResolvedPolicy:
    """A callable for ``policy`` (planner name, Planner, agent dir/name or callable).

    Raises:
        ConfigError: an unknown planner name, or an agent that does not match ``env_id``.
        CheckpointError: a missing, corrupt or mismatching agent.
    """
    from crowdnav_geo.policies.planners import PLANNERS, Planner, available_planners, make_planner

    if isinstance(policy, Planner):
        return ResolvedPolicy(policy, policy.name, dict(config))
    if isinstance(policy, (str, Path)):
        text = str(policy)
        if text in available_planners() or (isinstance(policy, str) and text in PLANNERS):
            return ResolvedPolicy(make_planner(text), text, dict(config))
        from crowdnav_geo.policies.training import agent_policy, find_agent

        folder = find_agent(text)
        if folder is None:
            make_planner(text)  # raises the unknown-planner error with suggestions
        assert folder is not None
        act, card = agent_policy(folder, env_id, config)
        seed = card.get("seed")
        return ResolvedPolicy(
            act,
            folder.name,
            {**card["config"], **dict(config)},
            None if seed is None else int(seed),
        )
    if callable(policy):
        return ResolvedPolicy(
            policy, getattr(policy, "__name__", type(policy).__name__), dict(config)
        )
    raise ConfigError(f"cannot evaluate {policy!r}: not a planner, an agent or a callable")


def evaluate_policy(
    policy: Any,
    env_id: str,
    *,
    episodes: int = 500,
    seed: int | None = None,
    config: Mapping[str, Any] | None = None,
    forecaster: str | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Run ``episodes`` test episodes of ``policy`` on ``env_id`` and aggregate them.

    Args:
        policy: A planner name (see :func:`~crowdnav_geo.policies.available_planners`), a
            :class:`~crowdnav_geo.policies.Planner`, an agent folder or a name under
            ``agents/``, or any ``observation -> action`` callable.
        env_id: Registered CrowdGeo id (an agent's card must name the same one).
        episodes: Number of episodes, seeds ``first_seed, first_seed + 1, ...``.
        seed: First seed; None: the id's fixed test set (10000 for the protocol ids), else 0.
        config: EnvConfig overrides (on top of an agent's own config).
        forecaster: Sets ``config["forecast"]["name"]`` (an agent must have been trained with it).
        progress: Show a progress bar (tqdm).

    Returns:
        ``{"env_id", "policy", "training_seed", "episodes", "first_seed", "config", "metrics",
        "per_episode"}`` (``training_seed``: an agent's, from its card; None otherwise);
        ``metrics`` is :func:`aggregate_episodes` plus ``success_ci``/``collision_ci``/
        ``timeout_ci`` (95 % Wilson), NaN as None.

    Raises:
        ConfigError: ``episodes < 1``, an unknown planner or env id, a bad config.
        CheckpointError: an agent whose files are missing or corrupt, or whose card names
            another env id, observation space or forecaster (raised before any step).
    """
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    if env_id not in gym.registry:
        from crowdnav_geo.registry import lookup

        lookup("environment id", env_id, dict(gym.registry))
    overrides = dict(config or {})
    if forecaster is not None:
        overrides["forecast"] = {**overrides.get("forecast", {}), "name": forecaster}
    act, label, overrides, training_seed = resolve_policy(policy, env_id, overrides)
    first = first_test_seed(env_id, seed)
    env = gym.make(env_id, config=overrides)
    indices: Any = range(episodes)
    if progress:
        from tqdm.auto import tqdm

        indices = tqdm(indices, desc=f"{label} on {env_id}", unit="episode")
    try:
        summaries = [run_episode(env, act, first + i) for i in indices]
    finally:
        env.close()
    metrics = with_intervals(aggregate_episodes(summaries))
    return {
        "env_id": env_id,
        "policy": label,
        "training_seed": training_seed,
        "episodes": episodes,
        "first_seed": first,
        "config": overrides,
        "metrics": json_ready(metrics),
        "per_episode": summaries,
    }


#: Columns of :func:`interval_table`: key, title, format (rates get their interval).
INTERVAL_COLUMNS = (
    ("success_rate", "Success [95 % CI]", "{:.3f}"),
    ("collision_rate", "Collision [95 % CI]", "{:.3f}"),
    ("timeout_rate", "Timeout [95 % CI]", "{:.3f}"),
    ("nav_time", "Nav. time [s]", "{:.2f}"),
    ("path_length", "Path [m]", "{:.2f}"),
    ("discomfort_frequency", "Discomfort", "{:.3f}"),
    ("intrusion_ratio", "Intrusion", "{:.3f}"),
    ("forecast_ade", "ADE [m]", "{:.3f}"),
    ("forecast_fde", "FDE [m]", "{:.3f}"),
)


def format_cell(metrics: Mapping[str, Any], key: str, fmt: str) -> str:
    """One table cell: the value (``n/a`` for None/NaN), plus its interval for a rate."""
    value = metrics.get(key)
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    text = fmt.format(value)
    ci = metrics.get(key.replace("_rate", "_ci")) if key in RATE_KEYS else None
    if ci is not None:
        text += f" [{ci[0]:.3f}, {ci[1]:.3f}]"
    return text


def interval_table(rows: Mapping[str, Mapping[str, Any]]) -> str:
    """A CrowdNav-style markdown table, one row per label, rates with 95 % Wilson intervals."""
    header = "| Method | " + " | ".join(t for _, t, _ in INTERVAL_COLUMNS) + " |"
    lines = [header, "|---" * (len(INTERVAL_COLUMNS) + 1) + "|"]
    for label, metrics in rows.items():
        cells = [format_cell(metrics, key, fmt) for key, _, fmt in INTERVAL_COLUMNS]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
