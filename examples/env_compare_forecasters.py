"""Compare forecasters in the loop: the predictive planner on CrowdGeo-v0 with each forecaster.

Run: ``python examples/env_compare_forecasters.py --episodes 20`` (about a minute). Prints the
CrowdNav-style table, with Wilson 95 % intervals of the success rates, and writes
``env_planner_forecasters[_<scenario>].{md,json}`` into ``--out`` (``--out docs/results``
refreshes the committed tables).
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import crowdnav_geo
from crowdnav_geo.envs.metrics import TABLE_LEGEND, json_ready, metrics_table, wilson_interval
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.policies import GoalSeekingPlanner, PredictivePlanner, evaluate_planner
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--env", default="CrowdGeo-v0", help="environment id")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per row")
    parser.add_argument("--seed", type=int, default=1000, help="first seed (held out from tuning)")
    parser.add_argument(
        "--forecasters",
        default="gnn,constant_velocity,oracle,none",
        help="comma-separated forecasters, one row each",
    )
    return parser


def results_name(env_id: str) -> str:
    """``env_planner_forecasters`` for CrowdGeo-v0, ``..._corridor`` for CrowdGeo-Corridor-v0."""
    scenario = env_id.removeprefix("CrowdGeo").removesuffix("-v0").strip("-").lower()
    return "env_planner_forecasters" + (f"_{scenario}" if scenario else "")


def success_intervals(rows: dict[str, dict[str, float]]) -> str:
    """One line per row: success rate with its Wilson 95 % interval."""
    lines = []
    for label, row in rows.items():
        n = int(row["episodes"])
        low, high = wilson_interval(round(row["success_rate"] * n), n)
        lines.append(f"- {label}: {row['success_rate']:.3f} [{low:.3f}, {high:.3f}] (n = {n})")
    return "\n".join(lines)


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out) / results_name(args.env)
    rows = {}
    for name in args.forecasters.split(","):
        env = gym.make(args.env, config={"forecast": {"name": name}})
        rows[f"predictive + {name}"], _ = evaluate_planner(
            env, PredictivePlanner().act, args.episodes, seed=args.seed
        )
        env.close()
    env = gym.make(args.env, config={"forecast": {"name": "constant_velocity"}})
    rows["goal-seeking (ignores the crowd)"], _ = evaluate_planner(
        env, GoalSeekingPlanner().act, args.episodes, seed=args.seed
    )
    table = metrics_table(rows)
    command = command_line(
        "examples/env_compare_forecasters.py",
        [
            *("--env", args.env, "--episodes", str(args.episodes), "--seed", str(args.seed)),
            *("--forecasters", args.forecasters, "--out", str(args.out)),
        ],
    )
    intervals = success_intervals(rows)
    print(f"{table}\n{TABLE_LEGEND}\n\nSuccess, Wilson 95 % interval:\n{intervals}")
    text = (
        f"# Planner with each forecaster in the loop ({args.env})\n\n"
        f"{args.episodes} episodes per row, seeds {args.seed}-{args.seed + args.episodes - 1}, "
        f"crowdnav-geo {crowdnav_geo.__version__}. Forecast ADE/FDE [m] are scored online against "
        "what the simulated pedestrians then did (all forecasts whose 12-frame horizon ended "
        "inside the episode); Scored = (forecast, pedestrian) pairs.\n\n"
        f"{table}\n\n{TABLE_LEGEND}\n\nSuccess rate with its Wilson 95 % interval:\n\n"
        f"{intervals}\n\nReproduce: `{command}`\n"
    )
    atomic_write_text(out.with_suffix(".md"), text)
    plain = {label: json_ready(row) for label, row in rows.items()}
    for label, row in rows.items():
        n = int(row["episodes"])
        plain[label]["success_ci95"] = list(wilson_interval(round(row["success_rate"] * n), n))
    atomic_write_json(out.with_suffix(".json"), {"command": command, "rows": plain})
    print(f"wrote {out.with_suffix('.md')} and .json")


if __name__ == "__main__":
    run_script(main)
