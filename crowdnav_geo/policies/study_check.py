"""Re-run stored navigation-study cells and compare them episode by episode.

``python -m crowdnav_geo.policies.study_check [--episodes 200] [--only KEY ...]`` runs the first
``--episodes`` test episodes of every stored cell under ``docs/results/navigation/`` (or those
whose key starts with an ``--only`` prefix) with this checkout's code, and prints, per cell, how
many episodes came out the same: the same outcome (success, collision or timeout), the same
number of steps, an identical summary, and the largest difference of a numeric metric between
episodes of the same length. Use it to check that a checkout reproduces the committed study, or
how much a change that alters arithmetic (not logic) moves it. ``--out FILE`` also writes the
table (markdown, atomically); the stored cells are never changed.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from crowdnav_geo.envs.metrics import json_ready
from crowdnav_geo.io import atomic_write_text
from crowdnav_geo.policies.evaluation import evaluate_policy
from crowdnav_geo.policies.study import FIRST_SEED, all_cells, load_cell, selected_cells
from crowdnav_geo.scripting import command_line, markdown_table

OUTCOMES = ("success", "collision", "timeout")


def largest_difference(old: Mapping[str, Any], new: Mapping[str, Any]) -> float:
    """The largest absolute difference between the two summaries' finite float metrics."""
    largest = 0.0
    for key, value in old.items():
        other = new.get(key)
        if isinstance(value, float) and isinstance(other, float):
            if math.isfinite(value) and math.isfinite(other):
                largest = max(largest, abs(value - other))
    return largest


def compare_episodes(
    stored: Sequence[Mapping[str, Any]], rerun: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """Counts of equal outcomes, lengths and summaries, and the largest metric difference."""
    pairs = list(zip(stored, rerun, strict=True))
    same_length = [(a, b) for a, b in pairs if a["steps"] == b["steps"]]
    return {
        "episodes": len(pairs),
        "same_outcome": sum(all(a[k] == b[k] for k in OUTCOMES) for a, b in pairs),
        "same_steps": len(same_length),
        "identical": sum(a == b for a, b in pairs),
        "largest_difference": max((largest_difference(a, b) for a, b in same_length), default=0.0),
    }


def check_cell(key: str, stored: Mapping[str, Any], episodes: int) -> dict[str, Any]:
    """Re-run the first ``episodes`` episodes of a stored cell and compare them."""
    count = min(episodes, int(stored["episodes"]))
    result = evaluate_policy(
        stored["policy"],
        stored["env_id"],
        episodes=count,
        seed=FIRST_SEED,
        forecaster=stored["forecaster"],
    )
    rerun = [json_ready(e) for e in result["per_episode"]]
    return {"cell": key, **compare_episodes(stored["per_episode"][:count], rerun)}


def main(argv: Sequence[str] | None = None) -> int:
    """Check the stored cells; print one table row per cell."""
    import torch

    import crowdnav_geo  # noqa: F401

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=200, help="episodes re-run per cell")
    parser.add_argument("--only", nargs="*", default=None, help="cell keys (prefix match)")
    parser.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    torch.set_num_threads(1)
    rows = []
    for cell in selected_cells(all_cells(), args.only):
        stored = load_cell(cell)
        if stored is None:
            continue
        found = check_cell(cell.key, stored, args.episodes)
        row = [str(found[k]) for k in ("cell", "episodes", "same_outcome", "same_steps")]
        rows.append([*row, str(found["identical"]), f"{found['largest_difference']:.1e}"])
        print(", ".join(rows[-1]), flush=True)
    if not rows:
        parser.error("no stored cell matches")
    headers = ["cell", "episodes", "same outcome", "same steps", "identical", "largest diff"]
    table = markdown_table(headers, rows)
    print(table)
    if args.out is not None:
        command = command_line(
            "-m", ["crowdnav_geo.policies.study_check", *(sys.argv[1:] if argv is None else argv)]
        )
        text = f"# Study cells re-run\n\n`{command}`, first seed {FIRST_SEED}.\n\n{table}\n"
        atomic_write_text(args.out, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
