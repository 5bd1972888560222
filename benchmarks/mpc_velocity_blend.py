"""Choose the MPC planner's ``velocity_blend`` on validation seeds, never on the test set.

Runs the ``mpc`` planner on ``--env`` (default ``CrowdGeo-CrowdNavPP-v0``) with each
``--blends`` value [s] (the forecast's weight ramps from 0 now to 1 at that time; the rest is the
human's current velocity) and ``--forecaster``, plus once with forecaster ``none``, over
``--episodes`` episodes from seed ``--first-seed`` (30000: a validation range, apart from the
test seeds 10000 onwards). Prints success / collision / timeout counts per setting.

Run: ``python benchmarks/mpc_velocity_blend.py`` (about 2 min per setting on one core). Writes
``mpc_velocity_blend.json`` into ``--out``.
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import torch

import crowdnav_geo
from crowdnav_geo.io import atomic_write_json
from crowdnav_geo.policies import make_planner, run_episode
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


def outcomes(env_id: str, forecaster: str, blend: float, first: int, n: int) -> dict[str, int]:
    """Success, collision and timeout counts of ``mpc`` over ``n`` episodes from seed ``first``."""
    env = gym.make(env_id, config={"forecast": {"name": forecaster}})
    planner = make_planner("mpc", velocity_blend=blend)
    counts = {"success": 0, "collision": 0, "timeout": 0}
    for seed in range(first, first + n):
        planner.reset()
        summary = run_episode(env, planner.act, seed=seed)
        kind = next((k for k in ("success", "collision") if summary[k]), "timeout")
        counts[kind] += 1
    env.close()
    return counts


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--env", default="CrowdGeo-CrowdNavPP-v0", help="environment id")
    parser.add_argument("--forecaster", default="gnn", help="forecaster the blend applies to")
    parser.add_argument(
        "--blends", type=float, nargs="+", default=[0.0, 0.8, 1.6, 3.2], help="blends [s]"
    )
    parser.add_argument("--episodes", type=int, default=200, help="episodes per setting")
    parser.add_argument("--first-seed", type=int, default=30_000, help="first validation seed")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out) / "mpc_velocity_blend.json"
    torch.set_num_threads(1)
    settings = [(args.forecaster, b) for b in args.blends] + [("none", 0.0)]
    rows = []
    print("| forecaster | velocity_blend [s] | success | collision | timeout |")
    print("|---|---|---|---|---|")
    for forecaster, blend in settings:
        counts = outcomes(args.env, forecaster, blend, args.first_seed, args.episodes)
        rows.append({"forecaster": forecaster, "velocity_blend": blend, **counts})
        print(
            f"| {forecaster} | {blend:g} | {counts['success']} | {counts['collision']} | "
            f"{counts['timeout']} |",
            flush=True,
        )
    atomic_write_json(
        out,
        {
            "benchmark": "mpc_velocity_blend",
            "command": command_line("benchmarks/mpc_velocity_blend.py"),
            "env_id": args.env,
            "episodes": args.episodes,
            "first_seed": args.first_seed,
            "cpu_count": os.cpu_count(),
            "crowdnav_geo": crowdnav_geo.__version__,
            "results": rows,
        },
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    run_script(main)
