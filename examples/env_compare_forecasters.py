"""Compare forecasters in the loop: the predictive planner on CrowdGeo-v0 with each forecaster.

Run: ``python examples/env_compare_forecasters.py --episodes 20`` (about a minute). Prints the
CrowdNav-style table and writes ``docs/results/env_planner_forecasters.{md,json}``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym

import crowdnav_geo
from crowdnav_geo.envs.metrics import json_ready, metrics_table
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.policies import GoalSeekingPlanner, PredictivePlanner, evaluate_planner

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="CrowdGeo-v0")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000, help="first seed (held out from tuning)")
    parser.add_argument("--forecasters", default="gnn,constant_velocity,oracle,none")
    parser.add_argument("--out", type=Path, default=RESULTS / "env_planner_forecasters")
    args = parser.parse_args()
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
    command = (
        f"python examples/env_compare_forecasters.py --env {args.env} --episodes {args.episodes} "
        f"--seed {args.seed} --forecasters {args.forecasters}"
    )
    print(table)
    text = (
        f"# Planner with each forecaster in the loop ({args.env})\n\n"
        f"{args.episodes} episodes per row, seeds {args.seed}-{args.seed + args.episodes - 1}, "
        f"crowdnav-geo {crowdnav_geo.__version__}. Forecast ADE/FDE [m] are scored online against "
        "what the simulated pedestrians then did (all forecasts whose 12-frame horizon ended "
        "inside the episode); Scored = (forecast, pedestrian) pairs.\n\n"
        f"{table}\n\nReproduce: `{command}`\n"
    )
    atomic_write_text(args.out.with_suffix(".md"), text)
    plain = {label: json_ready(row) for label, row in rows.items()}
    atomic_write_json(args.out.with_suffix(".json"), {"command": command, "rows": plain})
    print(f"wrote {args.out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
