"""Steps per second of CrowdGeo-v0 against the project's targets.

Cases (random holonomic actions; single envs: ``step()`` is timed, resets are timed apart and
reported as ms per reset; vector envs: their autoresets are inside the timing):

1. one env, 5 humans, no forecaster (target >= 5,000 steps/s);
2. one env, 20 humans, GNN forecast every step (dt = 0.4 s = the frame period; target >= 1,000);
3. ``BatchedForecastVectorEnv`` of 16 x 20 humans, GNN forecasts of all 16 in one forward pass
   (target >= 3,000 env-steps/s in total); ``ProcessBatchedVectorEnv``, the same split over
   worker processes (one batched forward pass per worker); and gymnasium's ``SyncVectorEnv``
   forecasting one env at a time.

Run: ``python benchmarks/env_step_speed.py`` (about a minute). Prints a markdown table and writes
``env_step_speed.{md,json}`` into ``--out`` (``--out docs/results`` refreshes the docs).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import crowdnav_geo
from crowdnav_geo.envs import CrowdGeoEnv
from crowdnav_geo.envs.process_vector_env import ProcessBatchedVectorEnv
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


def time_single(config: dict[str, Any], seconds: float, seed: int = 0) -> tuple[float, float]:
    """(steps/s of ``step()``, mean ``reset()`` time [ms]); resets are timed apart from steps."""
    env = CrowdGeoEnv(config=config)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1000)]
    for i in range(20):  # warm-up (first forward pass, caches)
        _, _, terminated, truncated, _ = env.step(actions[i])
        if terminated or truncated:
            env.reset()
    steps, resets, step_time, reset_time = 0, 0, 0.0, 0.0
    clock = time.perf_counter
    while step_time + reset_time < seconds:
        start = clock()
        for _ in range(10):
            _, _, terminated, truncated, _ = env.step(actions[steps % 1000])
            steps += 1
            if terminated or truncated:
                break
        step_time += clock() - start
        if terminated or truncated:
            start = clock()
            env.reset()
            reset_time += clock() - start
            resets += 1
    return steps / step_time, 1000.0 * reset_time / max(resets, 1)


def time_vector(envs: Any, seconds: float, seed: int = 0) -> float:
    """env-steps/s of a vector env (its autoresets included, as a vector env user sees them)."""
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n = envs.num_envs
    actions = rng.uniform(-1, 1, size=(100, n, 2)).astype(np.float32)
    for i in range(5):
        envs.step(actions[i])
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for i in range(20):
            envs.step(actions[i])
            steps += n
    rate = steps / (time.perf_counter() - start)
    envs.close()
    return rate


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--seconds", type=float, default=8.0, help="timed seconds per case")
    parser.add_argument("--forecaster", default="gnn", help="forecaster of cases 2 and 3")
    parser.add_argument("--num-envs", type=int, default=16, help="sub-envs of the vector cases")
    parser.add_argument("--workers", type=int, default=0, help="processes (0: CPUs, at most 4)")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out) / "env_step_speed.json"
    command = command_line("benchmarks/env_step_speed.py")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    torch.set_num_threads(1)
    fc = {"name": args.forecaster}
    n = args.num_envs
    twenty = {"num_humans": 20, "forecast": fc}
    five, five_reset = time_single({"num_humans": 5, "forecast": {"name": "none"}}, args.seconds)
    gnn20, gnn20_reset = time_single(twenty, args.seconds)
    batched = time_vector(BatchedForecastVectorEnv(n, config=twenty), args.seconds)
    workers = args.workers or min(4, os.cpu_count() or 1)
    processes = time_vector(
        ProcessBatchedVectorEnv(n, num_workers=workers, config=twenty), args.seconds
    )
    sync = gym.make_vec("CrowdGeo-v0", num_envs=n, vectorization_mode="sync", config=twenty)
    synced = time_vector(sync, args.seconds)
    cases = [
        ("1 env, 5 humans, no forecaster", 5000, five, five_reset),
        (f"1 env, 20 humans, {args.forecaster} every step", 1000, gnn20, gnn20_reset),
        (f"BatchedForecastVectorEnv {n} x 20 humans, {args.forecaster}", 3000, batched, None),
        (
            f"ProcessBatchedVectorEnv {n} x 20 humans, {workers} workers, {args.forecaster}",
            3000,
            processes,
            None,
        ),
        (f"gymnasium SyncVectorEnv {n} x 20 humans, {args.forecaster}", None, synced, None),
    ]
    lines = ["| Case | steps/s | target | met | reset [ms] |", "|---|---|---|---|---|"]
    rows = []
    for name, target, rate, reset_ms in cases:
        met = "n/a" if target is None else ("yes" if rate >= target else "NO")
        goal = "-" if target is None else f">= {target:,}"
        reset = "-" if reset_ms is None else f"{reset_ms:.2f}"
        lines.append(f"| {name} | {rate:,.0f} | {goal} | {met} | {reset} |")
        rows.append({"case": name, "steps_per_s": rate, "target": target, "reset_ms": reset_ms})
    table = "\n".join(lines)
    print(table)
    atomic_write_text(
        out.with_suffix(".md"),
        "# CrowdGeo step speed\n\n"
        f"`{command}` ({args.seconds} s per case) on {platform.machine()}, "
        f"{os.cpu_count()} CPUs, 1 torch thread, load average {load:.1f} at the start. "
        "Random holonomic actions; single-env rows time `step()` only (resets are timed apart); "
        "vector rows include their autoresets.\n\n"
        f"{table}\n",
    )
    atomic_write_json(
        out,
        {
            "benchmark": "env_step_speed",
            "command": command,
            "seconds_per_case": args.seconds,
            "crowdnav_geo": crowdnav_geo.__version__,
            "torch": torch.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
            "machine": platform.machine(),
            "results": rows,
        },
    )
    print(f"wrote {out} and {out.with_suffix('.md')}")


if __name__ == "__main__":
    run_script(main)
