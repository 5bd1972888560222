"""Trained agents over training seeds: each seed's test result, and the mean ± std per recipe.

``python -m crowdnav_geo.policies.seed_table --group LABEL RESULT [RESULT ...] [--group ...]
[--out FILE]`` reads, for every agent of a group (one recipe, several training seeds), a stored
test result: an agent's ``card.json`` (its ``eval``), a navigation-study cell
(``docs/results/navigation/<cell>.json``) or the file ``crowdgeo policy evaluate --out`` writes.
It prints one row per result (success, collision and their 95 % Wilson intervals, intrusion,
episodes, first test seed) and one row per group with the mean ± sample standard deviation over
its seeds. Where the first group and another both have every episode's outcome for a training
seed (study cells and ``evaluate --out`` files do; cards do not), a second table pairs them
episode by episode: the episodes only one of them solved (or collided in), with the exact
McNemar p-value. Results of one table must share a test set (the same first seed and episode
count): otherwise it stops with an error that names them.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from crowdnav_geo.envs.metrics import paired_outcomes
from crowdnav_geo.errors import ConfigError
from crowdnav_geo.io import atomic_write_text
from crowdnav_geo.scripting import command_line, markdown_table

METRICS = ("success_rate", "collision_rate", "intrusion_ratio")


def read_result(path: Path) -> dict[str, Any]:
    """``{"source", "seed", "episodes", "first_seed", "metrics", "per_episode"}`` of a result.

    ``path`` is an agent card, a study cell or an ``evaluate --out`` file; ``per_episode`` is
    None where the file keeps no per-episode outcomes (cards).

    Raises:
        ConfigError: an unreadable file, or one with no test result.
    """
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise ConfigError(f"{path}: cannot read a test result ({error})") from None
    result = data.get("eval") if "eval" in data else data
    if not isinstance(result, Mapping) or "metrics" not in result:
        raise ConfigError(f"{path}: holds no test result (an agent card without eval?)")
    seed = data.get("seed", data.get("training_seed"))
    if seed is None and "policy" in data:  # a study cell: the agent's own card has the seed
        from crowdnav_geo.policies.training import AGENTS_DIR

        card = AGENTS_DIR / str(data["policy"]) / "card.json"
        seed = json.loads(card.read_text(encoding="utf-8")).get("seed") if card.exists() else None
    episodes = result.get("per_episode")
    if episodes is not None and len(episodes) != int(result["episodes"]):
        raise ConfigError(
            f"{path}: {len(episodes)} per-episode outcomes for {result['episodes']} episodes"
        )
    return {
        "source": str(path),
        "seed": seed,
        "episodes": int(result["episodes"]),
        "first_seed": int(result["first_seed"]),
        "metrics": dict(result["metrics"]),
        "per_episode": episodes,
    }


def summarise(groups: Mapping[str, Sequence[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per group: the mean and sample std (0 for one seed) of each of :data:`METRICS`.

    Raises:
        ConfigError: results that do not share one test set.
    """
    test_sets = {(r["first_seed"], r["episodes"]) for rs in groups.values() for r in rs}
    if len(test_sets) > 1:
        sources = [
            f"{r['source']} ({r['episodes']} from {r['first_seed']})"
            for rs in groups.values()
            for r in rs
        ]
        raise ConfigError("results come from different test sets: " + "; ".join(sources))
    summary = {}
    for label, results in groups.items():
        row: dict[str, Any] = {"seeds": [r["seed"] for r in results]}
        for key in METRICS:
            values = [float(r["metrics"][key]) for r in results]
            row[key] = (
                statistics.fmean(values),
                statistics.stdev(values) if len(values) > 1 else 0.0,
            )
        summary[label] = row
    return summary


def _interval(metrics: Mapping[str, Any], key: str) -> str:
    low, high = metrics.get(key.replace("_rate", "_ci"), (None, None)) or (None, None)
    value = f"{metrics[key]:.3f}"
    return value if low is None else f"{value} [{low:.3f}, {high:.3f}]"


def seed_table(groups: Mapping[str, Sequence[dict[str, Any]]]) -> str:
    """The markdown table: one row per result, then one mean ± std row per group."""
    summary = summarise(groups)
    columns = ["recipe", "training seed", "success [95 % CI]", "collision [95 % CI]"]
    columns += ["intrusion", "episodes (first seed)"]
    rows: list[list[str]] = []
    for label, results in groups.items():
        for r in results:
            m = r["metrics"]
            success, collision = _interval(m, "success_rate"), _interval(m, "collision_rate")
            intrusion, test_set = (
                f"{100 * m['intrusion_ratio']:.1f} %",
                f"{r['episodes']} ({r['first_seed']})",
            )
            rows.append([label, str(r["seed"]), success, collision, intrusion, test_set])
    for label, row in summary.items():
        s, c, i = (row[k] for k in METRICS)
        rows.append(
            [
                f"{label}, mean ± std over {len(row['seeds'])} seeds",
                str(row["seeds"]),
                f"{s[0]:.3f} ± {s[1]:.3f}",
                f"{c[0]:.3f} ± {c[1]:.3f}",
                f"{100 * i[0]:.1f} ± {100 * i[1]:.1f} %",
                "-",
            ]
        )
    return markdown_table(columns, rows)


def paired_table(groups: Mapping[str, Sequence[dict[str, Any]]]) -> str | None:
    """The first group against each other one, per training seed both have per episode.

    Returns:
        A markdown table (success and collision: the episodes only one side had, exact McNemar
        p), or None when no seed of the first group has a partner with per-episode outcomes.
    """
    labels = list(groups)
    if len(labels) < 2:
        return None
    base = {r["seed"]: r for r in groups[labels[0]] if r["per_episode"] is not None}
    columns = ["comparison", "training seed", "paired episodes"]
    columns += ["success only in first / only in second (p)"]
    columns += ["collision only in first / only in second (p)"]
    rows = []
    for label in labels[1:]:
        for other in groups[label]:
            mine = base.get(other["seed"])
            if mine is None or other["per_episode"] is None:
                continue
            cells = []
            for key in ("success", "collision"):
                count, only_a, only_b, p = paired_outcomes(
                    mine["per_episode"], other["per_episode"], key
                )
                cells.append(f"{only_a} / {only_b} (p = {p:.3g})")
            rows.append([f"{labels[0]} vs {label}", str(other["seed"]), str(count), *cells])
    return markdown_table(columns, rows) if rows else None


def main(argv: Sequence[str] | None = None) -> int:
    """Print (and with ``--out`` write) the table of the given groups."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--group", nargs="+", action="append", required=True, metavar=("LABEL", "RESULT"),
        help="a recipe's label, then one result file (card.json or study cell) per seed",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = parser.parse_args(argv)
    groups: dict[str, list[dict[str, Any]]] = {}
    for label, *paths in args.group:
        if not paths:
            parser.error(f"--group {label}: give at least one result file")
        groups[label] = [read_result(Path(p)) for p in paths]
    try:
        table = seed_table(groups)
    except ConfigError as error:
        parser.error(str(error))
    paired = paired_table(groups)
    if paired is not None:
        table += "\n\nPaired over the same test episodes:\n\n" + paired
    print(table)
    if args.out is not None:
        command = command_line(
            "-m", ["crowdnav_geo.policies.seed_table", *(sys.argv[1:] if argv is None else argv)]
        )
        atomic_write_text(
            args.out, f"# Trained agents over training seeds\n\n`{command}`\n\n{table}\n"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
