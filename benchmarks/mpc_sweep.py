"""Choose MPC planner settings on validation seeds, never on the test set.

Runs the ``mpc`` planner on ``--env`` (default ``CrowdGeo-CrowdNavPP-v0``) with forecaster
``--forecaster`` once per setting: ``--param`` (a field of ``MpcPlannerConfig``) takes each of
``--values`` in turn, on top of the fixed ``--set key=value`` overrides. Every setting runs the
same ``--episodes`` episodes from seed ``--first-seed`` (30000: a validation range, apart from the
test seeds 10000 onwards). Prints success, collision and timeout rates with 95 % Wilson
intervals, the intrusion ratio and the navigation time per setting.

Examples:
    ``python benchmarks/mpc_sweep.py --param velocity_blend --values 0 0.8 1.6 3.2`` (how the
    default blend was chosen) and ``python benchmarks/mpc_sweep.py --param intrusion_weight
    --values 0 20 40`` (about 1.5 min per setting and 200 episodes on one core). Writes
    ``mpc_sweep_<param>[_<key>-<value> ...].json`` (the fixed overrides) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

import gymnasium as gym
import torch

import crowdnav_geo
from crowdnav_geo.envs.metrics import wilson_interval
from crowdnav_geo.io import atomic_write_json
from crowdnav_geo.policies import make_planner
from crowdnav_geo.policies.evaluation import evaluate_planner
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

COLUMNS = ("success_rate", "collision_rate", "timeout_rate")


def run_setting(args: argparse.Namespace, overrides: dict[str, Any]) -> dict[str, Any]:
    """The aggregate metrics of ``mpc`` with ``overrides`` over the validation episodes."""
    env = gym.make(args.env, config={"forecast": {"name": args.forecaster}})
    planner = make_planner("mpc", **overrides)
    metrics, _ = evaluate_planner(env, planner, args.episodes, seed=args.first_seed)
    env.close()
    return metrics


def rate_with_interval(metrics: dict[str, Any], key: str) -> str:
    """``rate [low, high]``: the rate ``key`` with its 95 % Wilson interval."""
    n = int(metrics["episodes"])
    low, high = wilson_interval(round(metrics[key] * n), n)
    return f"{metrics[key]:.3f} [{low:.3f}, {high:.3f}]"


def parse_value(text: str) -> Any:
    """A JSON value (number, bool) or, failing that, the text itself."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--env", default="CrowdGeo-CrowdNavPP-v0", help="environment id")
    parser.add_argument("--forecaster", default="gnn", help="forecaster of every setting")
    parser.add_argument("--param", required=True, help="MpcPlannerConfig field to sweep")
    parser.add_argument("--values", nargs="+", required=True, type=parse_value, help="its values")
    parser.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="fixed planner overrides"
    )
    parser.add_argument("--episodes", type=int, default=200, help="episodes per setting")
    parser.add_argument("--first-seed", type=int, default=30_000, help="first validation seed")
    return parser


def fixed_overrides(pairs: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` strings as a dict (values parsed as JSON where they parse)."""
    fixed = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise SystemExit(f"error: --set expects KEY=VALUE, got {pair!r}")
        fixed[key] = parse_value(value)
    return fixed


def main() -> None:
    args = build_parser().parse_args()
    if args.episodes < 1:
        raise SystemExit("error: --episodes must be >= 1")
    fixed = fixed_overrides(args.set)
    suffix = "".join(f"_{k}-{v}" for k, v in sorted(fixed.items()))
    out = output_folder(args.out) / f"mpc_sweep_{args.param}{suffix}.json"
    torch.set_num_threads(1)
    rows = []
    print(f"| {args.param} | success | collision | timeout | intrusion | nav. time [s] |")
    print("|---|---|---|---|---|---|")
    for value in args.values:
        metrics = run_setting(args, {**fixed, args.param: value})
        rows.append({args.param: value, **metrics})
        print(
            f"| {value} | {' | '.join(rate_with_interval(metrics, k) for k in COLUMNS)} | "
            f"{metrics['intrusion_ratio']:.3f} | {metrics['nav_time']:.2f} |",
            flush=True,
        )
    atomic_write_json(
        out,
        {
            "benchmark": "mpc_sweep",
            "command": command_line("benchmarks/mpc_sweep.py"),
            "env_id": args.env,
            "forecaster": args.forecaster,
            "fixed": fixed,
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
