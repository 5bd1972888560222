"""The forecasts-in-the-loop report: what each forecaster buys a planner, scene by scene.

For every scene (an env id plus config overrides) and every forecaster, the predictive planner
runs the same test episodes (seeds ``seed .. seed + episodes - 1``) with that forecaster in its
observation. Each (scene, forecaster) *cell* records:

- the planner's outcome: success, collision and timeout rates with 95 % Wilson intervals, the
  intrusion ratio, and every other column of :func:`~crowdnav_geo.envs.metrics.aggregate_episodes`;
- the online mean-forecast ADE/FDE of the forecaster driving the episode, split by frames of
  history seen.

The cell whose episodes the default ``gnn`` drives also scores *shadow* forecasters on the very
same histories (every forecaster gets the frames the env recorded, filled the same way), so their
accuracy is compared on identical inputs rather than on crowds that reacted to different robots.

Cells are written one JSON file each, atomically, so an interrupted report resumes where it
stopped; :func:`render_report` turns the folder into markdown.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crowdnav_geo.io import atomic_write_json

#: Forecasters of the report, in table order.
FORECASTERS = ("gnn", "constant_velocity", "linear", "oracle", "none")
#: Forecasters scored on the gnn cell's histories.
SHADOW_FORECASTERS = ("gnn", "gnn_paper", "constant_velocity", "linear")
#: First test seed: far from the forecasters' simulated training seeds (>= 10^6).
DEFAULT_SEED = 20000


@dataclass(frozen=True)
class Scene:
    """One column group of the report.

    Attributes:
        key: Short name used in file names and tables.
        env_id: Registered environment id.
        config: EnvConfig overrides.
        label: Human-readable description.
    """

    key: str
    env_id: str
    config: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""


SCENES = (
    Scene("circle10_sf", "CrowdGeo-v0", {"num_humans": 10}, "circle crossing, 10 social-force"),
    Scene("circle20_sf", "CrowdGeo-v0", {"num_humans": 20}, "circle crossing, 20 social-force"),
    Scene(
        "circle10_orca",
        "CrowdGeo-v0",
        {"num_humans": 10, "crowd": {"behavior": "orca"}},
        "circle crossing, 10 ORCA",
    ),
    Scene(
        "circle20_orca",
        "CrowdGeo-v0",
        {"num_humans": 20, "crowd": {"behavior": "orca"}},
        "circle crossing, 20 ORCA",
    ),
    Scene("corridor", "CrowdGeo-Corridor-v0", {}, "corridor, 10 social-force"),
    Scene("doorway", "CrowdGeo-Doorway-v0", {}, "doorway, 10 social-force"),
    Scene("replay_zara1", "CrowdGeo-Replay-v0", {}, "replay of zara1"),
    Scene("replay_eth", "CrowdGeo-Replay-v0", {"scenario": "replay_eth"}, "replay of eth"),
)


def scene_by_key(key: str) -> Scene:
    """The scene named ``key``."""
    from crowdnav_geo.errors import ConfigError

    for scene in SCENES:
        if scene.key == key:
            return scene
    raise ConfigError(f"unknown scene {key!r}; valid: {', '.join(s.key for s in SCENES)}")


class ShadowScorer:
    """Scores extra forecasters on an env's own recorded histories, frame by frame.

    Args:
        names: Library forecaster names.
        env: The environment (its fill mode and crowd choose the fill and the gnn weights).
    """

    def __init__(self, names: Sequence[str], env: Any) -> None:
        from crowdnav_geo.envs.forecasting import env_forecaster

        self.names = tuple(names)
        self.fill = env.unwrapped.config.forecast.history_fill
        crowd = env.unwrapped.sim.config
        self._forecasters = {
            name: env_forecaster(name, None, crowd.scenario, crowd.behavior) for name in self.names
        }
        self.metrics: dict[str, Any] = {}
        self._frames = 0

    def start(self, env: Any) -> None:
        """Begin an episode right after ``env.reset``."""
        from crowdnav_geo.envs.metrics import EpisodeMetrics

        self.metrics = {name: EpisodeMetrics(0.0, 0.4) for name in self.names}
        self._frames = 0
        self.observe(env)

    def observe(self, env: Any) -> None:
        """Record the frames the env appended since the last call and forecast from the newest."""
        from crowdnav_geo.envs.config import OBS_FRAMES
        from crowdnav_geo.envs.forecasting import fill_history, predict_batch
        from crowdnav_geo.envs.metrics import frames_seen

        history = env.unwrapped.sim.history
        new = history.frames_appended - self._frames
        if new <= 0:
            return
        positions, present = history.last(min(new, history.capacity))
        for name in self.names:
            for frame in range(len(present)):
                self.metrics[name].record_frame(positions[frame], present[frame])
        self._frames = history.frames_appended
        window, seen_mask = history.last(OBS_FRAMES)
        filled, mask = fill_history(window, seen_mask, self.fill)
        seen = frames_seen(seen_mask)
        for name, forecaster in self._forecasters.items():
            (forecast,) = predict_batch(forecaster, [filled], [mask])
            self.metrics[name].record_forecast(forecast, seen)

    def summaries(self) -> dict[str, dict[str, Any]]:
        """Per forecaster, the episode summary of its shadow metrics."""
        return {name: m.summary("timeout", 0.0) for name, m in self.metrics.items()}


def run_cell(
    scene: Scene,
    forecaster: str,
    episodes: int,
    seed: int = DEFAULT_SEED,
    planner: str = "predictive",
    shadow: Sequence[str] = (),
) -> dict[str, Any]:
    """Run one (scene, forecaster) cell.

    Args:
        scene: The scene.
        forecaster: ``forecast.name`` of the env.
        episodes: Test episodes, seeds ``seed, seed + 1, ...``.
        seed: First seed.
        planner: Planner registry name.
        shadow: Forecasters to score on this cell's histories.

    Returns:
        JSON-ready cell results.
    """
    import gymnasium as gym
    import torch

    from crowdnav_geo.envs.metrics import aggregate_episodes, json_ready, split_by_frames_seen
    from crowdnav_geo.policies.planners import make_planner

    torch.set_num_threads(1)
    config = dict(scene.config)
    config["forecast"] = {**dict(config.get("forecast", {})), "name": forecaster}
    env = gym.make(scene.env_id, config=config)
    policy = make_planner(planner)
    scorer = ShadowScorer(shadow, env) if shadow else None
    summaries, shadows = [], []
    for episode in range(episodes):
        observation, _ = env.reset(seed=seed + episode)
        policy.reset()
        if scorer is not None:
            scorer.start(env)
        while True:
            observation, _, terminated, truncated, info = env.step(policy.act(observation))
            if scorer is not None:
                scorer.observe(env)
            if terminated or truncated:
                summaries.append(dict(info["episode_metrics"]))
                break
        if scorer is not None:
            shadows.append(scorer.summaries())
    env.close()
    aggregate = aggregate_episodes(summaries)
    cell: dict[str, Any] = {
        "scene": scene.key,
        "env_id": scene.env_id,
        "config": config,
        "forecaster": forecaster,
        "planner": planner,
        "episodes": episodes,
        "seeds": [seed, seed + episodes - 1],
        "aggregate": json_ready(aggregate),
        "intervals": outcome_intervals(summaries),
        "by_frames_seen": _strict(split_by_frames_seen(summaries)),
    }
    if shadows:
        cell["shadow_by_frames_seen"] = {
            name: _strict(split_by_frames_seen([s[name] for s in shadows])) for name in shadow
        }
    return cell


def outcome_intervals(summaries: Sequence[Mapping[str, Any]]) -> dict[str, list[float]]:
    """95 % Wilson intervals of the success, collision and timeout rates."""
    from crowdnav_geo.envs.metrics import wilson_interval

    n = len(summaries)
    return {
        key: list(wilson_interval(sum(bool(s[key]) for s in summaries), n))
        for key in ("success", "collision", "timeout")
    }


def _strict(split: Mapping[int, Mapping[str, float]]) -> dict[str, dict[str, float | None]]:
    return {
        str(k): {name: (None if math.isnan(v) else v) for name, v in values.items()}
        for k, values in split.items()
    }


def cell_path(folder: str | os.PathLike[str], scene: str, forecaster: str) -> Path:
    """Where a cell's JSON lives."""
    return Path(folder) / f"{scene}--{forecaster}.json"


def _run_and_write(job: tuple[str, str, int, int, str, str]) -> str:
    key, forecaster, episodes, seed, planner, folder = job
    shadow = SHADOW_FORECASTERS if forecaster == "gnn" else ()
    cell = run_cell(scene_by_key(key), forecaster, episodes, seed, planner, shadow)
    path = cell_path(folder, key, forecaster)
    atomic_write_json(path, cell)
    return str(path)


def run_report(
    folder: str | os.PathLike[str],
    scenes: Iterable[str],
    forecasters: Iterable[str] = FORECASTERS,
    episodes: int = 200,
    seed: int = DEFAULT_SEED,
    planner: str = "predictive",
    jobs: int = 1,
) -> list[str]:
    """Run every missing cell (finished cells with the same episodes and seed are kept).

    Args:
        folder: Cell folder.
        scenes: Scene keys.
        forecasters: Forecaster names.
        episodes: Episodes per cell.
        seed: First seed.
        planner: Planner name.
        jobs: Worker processes (one core each).

    Returns:
        Paths of the cells written in this call.
    """
    todo = []
    for key in scenes:
        scene_by_key(key)
        for name in forecasters:
            path = cell_path(folder, key, name)
            if path.is_file():
                done = json.loads(path.read_text())
                if done.get("episodes") == episodes and done.get("seeds", [None])[0] == seed:
                    continue
            todo.append((key, name, episodes, seed, planner, str(folder)))
    Path(folder).mkdir(parents=True, exist_ok=True)
    if jobs <= 1:
        return [_run_and_write(job) for job in todo]
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        return list(pool.imap_unordered(_run_and_write, todo))


def load_cells(folder: str | os.PathLike[str]) -> dict[tuple[str, str], dict[str, Any]]:
    """Every cell in ``folder``, keyed by (scene, forecaster)."""
    cells = {}
    for path in sorted(Path(folder).glob("*--*.json")):
        cell = json.loads(path.read_text())
        cells[(cell["scene"], cell["forecaster"])] = cell
    return cells


def _rate(cell: Mapping[str, Any], key: str) -> str:
    low, high = cell["intervals"][key]
    return f"{cell['aggregate'][f'{key}_rate']:.3f} [{low:.3f}, {high:.3f}]"


def _err(split: Mapping[str, Mapping[str, float | None]], k: str = "0") -> str:
    values = split.get(k, {})
    if not values or not values.get("pairs"):
        return "n/a"
    return f"{values['ade']:.3f} / {values['fde']:.3f}"


def render_report(folder: str | os.PathLike[str]) -> str:
    """The markdown report of every cell in ``folder``."""
    cells = load_cells(folder)
    lines = [
        "# Forecasts in the loop",
        "",
        "The predictive planner with each forecaster in its observation, on the same test "
        "episodes per scene. Rates are over the episodes with 95 % Wilson intervals. "
        "Intrusion is the share of steps the robot spent inside a *forecast* human disc (the "
        "env's definition), so it measures each forecaster against itself: `none` forecasts "
        "nothing and has none by construction, and it is not comparable across rows. "
        "ADE/FDE [m] are the online mean-forecast errors of the forecaster driving the "
        "episode, over every scored (forecast, pedestrian) pair; the per-scene table below "
        "scores every forecaster on the same histories. The oracle is the simulation's "
        "contact-free look-ahead (replay: the recording), so it is not exact where contacts "
        "or exits happen.",
        "",
    ]
    for scene in SCENES:
        row_cells = [cells[(scene.key, f)] for f in FORECASTERS if (scene.key, f) in cells]
        if not row_cells:
            continue
        first = row_cells[0]
        lines += [
            f"## {scene.label} (`{scene.env_id}`, config `{json.dumps(dict(scene.config))}`)",
            "",
            f"{first['episodes']} episodes, seeds {first['seeds'][0]}-{first['seeds'][1]}, "
            f"planner `{first['planner']}`.",
            "",
            "| Forecaster | Success | Collision | Timeout | Intrusion | Nav. time [s] "
            "| Online ADE / FDE [m] |",
            "|---|---|---|---|---|---|---|",
        ]
        for cell in row_cells:
            agg = cell["aggregate"]
            nav = agg.get("nav_time")
            lines.append(
                f"| {cell['forecaster']} | {_rate(cell, 'success')} | "
                f"{_rate(cell, 'collision')} | {_rate(cell, 'timeout')} | "
                f"{agg['intrusion_ratio']:.3f} | {'n/a' if nav is None else f'{nav:.2f}'} | "
                f"{_err(cell['by_frames_seen'])} |"
            )
        gnn = cells.get((scene.key, "gnn"))
        if gnn and "shadow_by_frames_seen" in gnn:
            lines += ["", *shadow_table(gnn["shadow_by_frames_seen"])]
        lines.append("")
    return "\n".join(lines)


def shadow_table(shadow: Mapping[str, Mapping[str, Mapping[str, float | None]]]) -> list[str]:
    """Markdown lines: each forecaster's ADE / FDE on the gnn cell's histories, by frames seen."""
    frames = [str(k) for k in range(1, 9)]
    header = "| Same histories | " + " | ".join(f"{k} seen" for k in frames) + " | All | vs CV |"
    lines = [
        "Mean-forecast ADE / FDE [m] of each forecaster on the histories of the gnn episodes, "
        "by frames of history seen (the last row counts the scored pairs):",
        "",
        header,
        "|---" * (len(frames) + 3) + "|",
    ]
    cv = shadow.get("constant_velocity", {}).get("0", {}).get("ade")
    for name, split in shadow.items():
        ade = split.get("0", {}).get("ade")
        ratio = f"{ade / cv:.2f}" if ade is not None and cv else "n/a"
        cells = " | ".join(_err(split, k) for k in frames)
        lines.append(f"| {name} | {cells} | {_err(split)} | {ratio} |")
    any_split = next(iter(shadow.values()))
    counts = " | ".join(f"{(any_split.get(k) or {}).get('pairs', 0):.0f}" for k in [*frames, "0"])
    lines.append(f"| pairs | {counts} | |")
    return lines
