"""Where a CrowdGeo-v0 step goes: the world, the forecaster's forward pass, and the env itself.

One env, 20 humans, GNN forecast every step, 3,000 steps of small random actions; the simulation's
``step`` and the forecaster's ``predict`` are timed from inside, the rest is the environment's own
work (observation, reward, metrics, history filling, forecast post-processing).

Run: ``python benchmarks/env_step_breakdown.py`` (under a minute). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs import CrowdGeoEnv
from crowdnav_geo.scripting import run_script, script_parser


def timed(function: Any, bucket: dict[str, float], key: str) -> Any:
    def wrapper(*args: Any) -> Any:
        start = time.perf_counter()
        result = function(*args)
        bucket[key] += time.perf_counter() - start
        return result

    return wrapper


def build_parser() -> argparse.ArgumentParser:
    """The script's options (it writes no file)."""
    parser = script_parser(__doc__)
    parser.add_argument("--steps", type=int, default=3000, help="timed environment steps")
    parser.add_argument("--humans", type=int, default=20, help="humans in the crowd")
    parser.add_argument("--forecaster", default="gnn", help="forecaster in the loop")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    torch.set_num_threads(1)
    env = CrowdGeoEnv(config={"num_humans": args.humans, "forecast": {"name": args.forecaster}})
    bucket = {"sim": 0.0, "forecaster": 0.0}
    forecaster = env._forecaster
    if forecaster is not None:
        forecaster.predict = timed(forecaster.predict, bucket, "forecaster")
    env.reset(seed=0)
    env.sim.step = timed(env.sim.step, bucket, "sim")
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (args.steps, 2)).astype(np.float32)
    total = 0.0
    for action in actions:
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        total += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
            env.sim.step = timed(type(env.sim).step.__get__(env.sim), bucket, "sim")
    n = args.steps
    own = total - bucket["sim"] - bucket["forecaster"]
    print(f"| 1 env, {args.humans} humans, {args.forecaster} | us/step | share |")
    print("|---|---|---|")
    for name, seconds in [
        ("simulation step", bucket["sim"]),
        ("forecaster predict", bucket["forecaster"]),
        ("environment (obs, reward, metrics, ...)", own),
        ("total", total),
    ]:
        print(f"| {name} | {1e6 * seconds / n:.0f} | {seconds / total:.0%} |")


if __name__ == "__main__":
    run_script(main)
