"""Online forecast error of every history fill on replayed ETH/UCY crowds, by frames seen.

A pedestrian that enters mid-episode has fewer than 8 observed frames; the environment fills the
missing ones as ``forecast.history_fill`` says (``crowdnav_geo.envs.forecasting.fill_history``).
This runs ``CrowdGeo-Replay-v0`` on each recording for every (forecaster, fill) pair over the same
seeds and reports the environment's own online scores (``info["episode_metrics"]``, pooled by
``crowdnav_geo.envs.metrics.split_by_frames_seen``): mean-forecast ADE/FDE split by frames of
history seen (1..8). The robot stands at its start whatever the forecast (an episode ends when a
replayed pedestrian walks into it, or at the time limit; standing scores about three times the
pairs per episode of driving at the goal, which collides as often), and replayed pedestrians follow
their recording, so every row scores the same (forecast, pedestrian) pairs.

Run: ``python benchmarks/history_fill.py --out docs/results`` (writes ``history_fill.{md,json}``
into ``--out`` after every row; a rerun with the same episodes and seed resumes, ``--render`` only
rewrites the .md).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import crowdnav_geo  # registers the env ids
from crowdnav_geo.envs.forecasting import HISTORY_FILLS
from crowdnav_geo.envs.metrics import frames_seen_table, split_by_frames_seen
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import output_folder, run_script, script_parser


def run_episodes(
    recording: str, forecaster: str, fill: str, seeds: range
) -> tuple[list[dict[str, Any]], str]:
    """Episode summaries of ``CrowdGeo-Replay-v0`` on ``recording`` for one forecaster and fill.

    Returns:
        The summaries, and the forecaster's weight file relative to the package ("-" if none).
    """
    config = {
        "scenario": f"replay_{recording}",
        "forecast": {"name": forecaster, "history_fill": fill},
    }
    env = gym.make("CrowdGeo-Replay-v0", config=config)
    checkpoint = getattr(getattr(env.unwrapped, "_forecaster", None), "checkpoint", None)
    package = Path(crowdnav_geo.__file__).parent.parent
    weights = "-" if checkpoint is None else str(Path(checkpoint).resolve().relative_to(package))
    summaries = []
    stand = np.zeros(2, np.float32)
    for seed in seeds:
        env.reset(seed=seed)
        while True:
            _, _, terminated, truncated, info = env.step(stand)
            if terminated or truncated:
                summaries.append(info["episode_metrics"])
                break
    env.close()
    return summaries, weights


def partial_ade(split: dict[int, dict[str, float]]) -> float:
    """Pair-weighted ADE [m] over 2..7 frames seen, where the fills differ."""
    pairs = sum(split[k]["pairs"] for k in range(2, 8))
    if not pairs:
        return math.nan
    return sum(split[k]["pairs"] * split[k]["ade"] for k in range(2, 8)) / pairs


def render(saved: dict[str, Any]) -> str:
    """The markdown report of a results file (see :func:`main`)."""
    sections = []
    for recording in sorted(saved["recordings"]):
        run = saved["recordings"][recording]
        rows = {label: {int(k): _from_json(cell) for k, cell in split.items()}
                for label, split in sorted(run["rows"].items())}  # fmt: skip
        first = next(iter(rows.values()))
        partial = 1.0 - first[8]["pairs"] / first[0]["pairs"] if first[0]["pairs"] else math.nan
        best = []
        for forecaster in dict.fromkeys(label.split(", ")[0] for label in rows):
            mine = {label.split(", ")[1]: split for label, split in rows.items()
                    if label.split(", ")[0] == forecaster}  # fmt: skip
            if len(mine) == 1:
                best.append(f"- {forecaster}: only `{next(iter(mine))}` measured")
                continue
            if len({round(split[0]["ade"], 12) for split in mine.values()}) == 1:
                best.append(f"- {forecaster}: every fill gives the same forecasts")
                continue
            by_all = min(mine, key=lambda fill: mine[fill][0]["ade"])
            by_partial = min(mine, key=lambda fill: partial_ade(mine[fill]))
            ades = ", ".join(f"{fill} {partial_ade(split):.3f}" for fill, split in mine.items())
            best.append(
                f"- {forecaster}: lowest ADE over all pairs with `{by_all}` "
                f"({mine[by_all][0]['ade']:.3f} m); over 2-7 frames seen with `{by_partial}` "
                f"(ADE there: {ades})"
            )
        seeds = f"seeds {run['seed']}-{run['seed'] + run['episodes'] - 1}"
        sections.append(
            f"## {recording}\n\n`{run['command']}` ({run['episodes']} episodes, {seeds}). "
            f"{100 * partial:.1f} % of the scored pairs had fewer than 8 frames of history.\n\n"
            f"{frames_seen_table(rows)}\n\n" + "\n".join(best) + "\n"
        )
    weights = saved["weights"]
    return (
        "# History fills: online forecast error by frames of history seen\n\n"
        "`CrowdGeo-Replay-v0`, the robot standing at its start. Episodes start with the "
        "recording's own past, so a pedestrian has fewer than 8 frames only if its recorded "
        "track began less than 3.2 s earlier (most of them enter mid-episode). Each cell: online "
        "mean-forecast ADE / FDE [m] over the scored (forecast, pedestrian) pairs made with that "
        "many frames of history seen; every row of a recording scores the same pairs. Fills: "
        "`repeat` (a standing start), `extrapolate` (the first observed velocity backwards, the "
        "default), `extrapolate_mean` (the mean observed velocity backwards); with 1 frame seen "
        "all three are the same, and constant velocity (the last displacement) does not depend "
        "on them. Weights: "
        + ", ".join(f"{name} `{path}`" for name, path in sorted(weights.items()) if path != "-")
        + ".\n\n"
        + "\n".join(sections)
    )


def _from_json(cell: dict[str, float | None]) -> dict[str, float]:
    return {key: math.nan if value is None else value for key, value in cell.items()}


def _to_json(split: dict[int, dict[str, float]]) -> dict[str, dict[str, float | None]]:
    return {
        str(k): {key: None if math.isnan(v) else v for key, v in cell.items()}
        for k, cell in split.items()
    }


def main() -> None:
    parser = script_parser(__doc__, out=True)
    parser.add_argument(
        "--recordings", nargs="+", default=["zara1", "eth"], help="replayed scenes to run"
    )
    parser.add_argument(
        "--forecasters",
        nargs="+",
        default=["constant_velocity", "linear", "gnn", "gnn_paper"],
        help="env forecaster names (gnn: the env default; gnn_paper: the paper's network)",
    )
    parser.add_argument(
        "--fills",
        nargs="+",
        default=list(HISTORY_FILLS),
        choices=HISTORY_FILLS,
        help="history fills to compare",
    )
    parser.add_argument("--episodes", type=int, default=100, help="episodes per recording")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument(
        "--render", action="store_true", help="only rewrite the .md from the existing .json"
    )
    args = parser.parse_args()
    results = output_folder(args.out) / "history_fill.json"
    # The results file is rewritten after every (forecaster, fill) and a rerun skips what it
    # holds for the same recording, episodes and seed: an interrupted run resumes.
    saved: dict[str, Any] = {"weights": {}, "recordings": {}}
    if results.exists():
        saved = json.loads(results.read_text(encoding="utf-8"))
    if args.render:
        atomic_write_text(results.with_suffix(".md"), render(saved))
        return
    torch.set_num_threads(1)
    seeds = range(args.seed, args.seed + args.episodes)
    for recording in args.recordings:
        command = (
            f"python benchmarks/history_fill.py --out {args.out} --recordings {recording} "
            f"--forecasters {' '.join(args.forecasters)} --fills {' '.join(args.fills)} "
            f"--episodes {args.episodes} --seed {args.seed}"
        )
        run = saved["recordings"].get(recording, {})
        if (run.get("episodes"), run.get("seed")) != (args.episodes, args.seed):
            run = {"episodes": args.episodes, "seed": args.seed, "rows": {}}
        run["command"] = command
        saved["recordings"][recording] = run
        for forecaster in args.forecasters:
            for fill in args.fills:
                label = f"{forecaster}, {fill}"
                if label in run["rows"]:
                    continue
                start = time.perf_counter()
                summaries, weights = run_episodes(recording, forecaster, fill, seeds)
                split = split_by_frames_seen(summaries)
                saved["weights"][forecaster] = weights
                run["rows"][label] = _to_json(split)
                atomic_write_json(results, saved)
                atomic_write_text(results.with_suffix(".md"), render(saved))
                print(
                    f"{recording:6s} {label:32s} ADE {split[0]['ade']:.3f} FDE "
                    f"{split[0]['fde']:.3f} pairs {split[0]['pairs']:.0f} "
                    f"({time.perf_counter() - start:.0f} s)",
                    flush=True,
                )
    print(render(saved))


if __name__ == "__main__":
    run_script(main)
