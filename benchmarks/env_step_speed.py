"""Steps per second of CrowdGeo-v0 against the project's targets, cases alternating.

Cases (random holonomic actions; single envs: ``step()`` is timed, resets are timed apart and
reported as ms per reset; vector envs: their autoresets are inside the timing):

1. one env, 5 humans, no forecaster (the peers' comparison: ``benchmarks/peers/crowdnav_speed.py``);
2. one env, 20 humans, GNN forecast every step (dt = 0.4 s = the frame period; target >= 1,200);
3. ``BatchedForecastVectorEnv`` of 16 x 20 humans, GNN forecasts of all 16 in one forward pass
   (target >= 3,000 env-steps/s in total); ``ProcessBatchedVectorEnv``, the same split into
   shares, one stepped in this process and one per worker process (one batched forward pass per
   share); and gymnasium's ``SyncVectorEnv`` forecasting one env at a time.

Every repetition runs each case once, in turn, so a change of load on the machine hits all of
them; the table gives the median over ``--repeats`` repetitions, the range, and ``uptime``'s load.

Run: ``python benchmarks/env_step_speed.py`` (about a minute). Prints a markdown table and writes
``env_step_speed.{md,json}`` into ``--out`` (``--out docs/results`` refreshes the docs).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from _machine import uptime_load

import crowdnav_geo
from crowdnav_geo.envs import CrowdGeoEnv
from crowdnav_geo.envs.process_vector_env import ProcessBatchedVectorEnv
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

#: A case: run this many steps, return (timed seconds, env-steps done, reset seconds, resets).
Case = Callable[[int], tuple[float, int, float, int]]


def single_case(config: dict[str, Any], seed: int = 0) -> Case:
    """One env; ``step()`` timed alone, resets timed apart."""
    env = CrowdGeoEnv(config=config)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1000)]
    count = [0]
    clock = time.perf_counter

    def run(steps: int) -> tuple[float, int, float, int]:
        step_time, reset_time, resets = 0.0, 0.0, 0
        for _ in range(steps):
            count[0] += 1
            start = clock()
            _, _, terminated, truncated, _ = env.step(actions[count[0] % 1000])
            step_time += clock() - start
            if terminated or truncated:
                start = clock()
                env.reset()
                reset_time += clock() - start
                resets += 1
        return step_time, steps, reset_time, resets

    return run


def vector_case(envs: Any, seed: int = 0) -> Case:
    """A vector env; its autoresets inside the timing, as a vector env user sees them."""
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n = envs.num_envs
    actions = rng.uniform(-1, 1, size=(100, n, 2)).astype(np.float32)
    count = [0]

    def run(steps: int) -> tuple[float, int, float, int]:
        start = time.perf_counter()
        for _ in range(steps):
            count[0] += 1
            envs.step(actions[count[0] % 100])
        return time.perf_counter() - start, steps * n, 0.0, 0

    return run


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--repeats", type=int, default=5, help="alternating repetitions")
    parser.add_argument("--steps", type=int, default=2000, help="single-env steps per repetition")
    parser.add_argument(
        "--vector-steps", type=int, default=100, help="vector-env steps per repetition"
    )
    parser.add_argument("--forecaster", default="gnn", help="forecaster of cases 2 and 3")
    parser.add_argument("--num-envs", type=int, default=16, help="sub-envs of the vector cases")
    parser.add_argument(
        "--workers", type=int, default=0, help="shares of the process case (0: CPUs, at most 4)"
    )
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out) / "env_step_speed.json"
    command = command_line("benchmarks/env_step_speed.py")
    torch.set_num_threads(1)
    fc = {"name": args.forecaster}
    n = args.num_envs
    twenty = {"num_humans": 20, "forecast": fc}
    workers = args.workers or min(4, os.cpu_count() or 1)
    process_env = ProcessBatchedVectorEnv(n, num_workers=workers, config=twenty)
    sync = gym.make_vec("CrowdGeo-v0", num_envs=n, vectorization_mode="sync", config=twenty)
    cases: list[tuple[str, int | None, Case, int]] = [
        (
            "1 env, 5 humans, no forecaster",
            None,
            single_case({"num_humans": 5, "forecast": {"name": "none"}}),
            args.steps,
        ),
        (
            f"1 env, 20 humans, {args.forecaster} every step",
            1200,
            single_case(twenty),
            max(args.steps // 4, 1),
        ),
        (
            f"BatchedForecastVectorEnv {n} x 20 humans, {args.forecaster}",
            3000,
            vector_case(BatchedForecastVectorEnv(n, config=twenty)),
            args.vector_steps,
        ),
        (
            f"ProcessBatchedVectorEnv {n} x 20 humans, {workers} shares (one in this process), "
            f"{args.forecaster}",
            3000,
            vector_case(process_env),
            args.vector_steps,
        ),
        (
            f"gymnasium SyncVectorEnv {n} x 20 humans, {args.forecaster}",
            None,
            vector_case(sync),
            max(args.vector_steps // 4, 1),
        ),
    ]
    for _, _, run, _ in cases:  # warm-up: first forward passes, numba, caches
        run(5)
    rates: list[list[float]] = [[] for _ in cases]
    reset_ms: list[list[float]] = [[] for _ in cases]
    for _ in range(args.repeats):
        for k, (_, _, run, steps) in enumerate(cases):
            seconds, done, reset_seconds, resets = run(steps)
            rates[k].append(done / seconds)
            if resets:
                reset_ms[k].append(1000.0 * reset_seconds / resets)
    load = uptime_load()
    process_env.close()
    sync.close()
    lines = [
        "| Case | steps/s (median) | range | target | met | reset [ms] | load (1, 5, 15 min) |",
        "|---|---|---|---|---|---|---|",
    ]
    rows = []
    for (name, target, _, _), case_rates, case_resets in zip(cases, rates, reset_ms, strict=True):
        rate = statistics.median(case_rates)
        met = "n/a" if target is None else ("yes" if rate >= target else "NO")
        goal = "-" if target is None else f">= {target:,}"
        reset = f"{statistics.median(case_resets):.2f}" if case_resets else "-"
        spread = f"{min(case_rates):,.0f}-{max(case_rates):,.0f}"
        lines.append(f"| {name} | {rate:,.0f} | {spread} | {goal} | {met} | {reset} | {load} |")
        rows.append({"case": name, "steps_per_s": case_rates, "median": rate, "target": target})
    table = "\n".join(lines)
    print(table)
    atomic_write_text(
        out.with_suffix(".md"),
        "# CrowdGeo step speed\n\n"
        f"`{command}` on {platform.machine()}, {os.cpu_count()} CPUs, 1 torch thread: "
        f"{args.repeats} alternating repetitions (medians; range beside; `uptime` load at the "
        "end). Random holonomic actions; single-env rows time `step()` only (resets are timed "
        "apart); vector rows include their autoresets. The comparison with CrowdNav and "
        "CrowdNav++ side by side is in [peers_crowdnav.md](peers_crowdnav.md) and "
        "[peers_crowdnavpp.md](peers_crowdnavpp.md).\n\n"
        f"{table}\n",
    )
    atomic_write_json(
        out,
        {
            "benchmark": "env_step_speed",
            "command": command,
            "repeats": args.repeats,
            "crowdnav_geo": crowdnav_geo.__version__,
            "torch": torch.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
            "machine": platform.machine(),
            "uptime_load": load,
            "results": rows,
        },
    )
    print(f"wrote {out} and {out.with_suffix('.md')}")


if __name__ == "__main__":
    run_script(main)
