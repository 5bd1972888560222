"""Where two cores lose the 16 x 20-human vector env's speed: shares alone, together, in step.

Every case steps shares of 8 ``CrowdGeo-v0`` sub-envs (20 social-force humans, a GNN forecast
every step, random actions in [-1, 1], autoresets inside the timing), 1 torch thread per process:

1. **one share alone**: a ``BatchedForecastVectorEnv`` of 8 in one process;
2. **two shares side by side**: two such processes started together, each stepping on its own
   (what 2 cores give with no coordination: the ceiling of any 2-share vector env);
3. **two shares in lockstep**: ``ProcessBatchedVectorEnv(16, 2)``'s design (this process steps
   share 0, a worker process share 1, every step waits for both, and the worker runs its next
   step's autoresets right after its reply), with each share's step timed where it runs, so the
   table splits the step into the shares' work, the wait for the slower one and the messages. The
   worker's early resets are not inside its step time.

Cases alternate over ``--repeats`` rounds (medians reported). Run: ``python
benchmarks/vector_share_scaling.py`` (about three minutes); writes
``vector_share_scaling.{md,json}`` into ``--out``.
"""

from __future__ import annotations

import multiprocessing as mp
import platform
import statistics
import time
from typing import Any

import numpy as np
import torch
from _machine import uptime_load

from crowdnav_geo.envs.share_link import SharePool, serve
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

SCRIPT = "benchmarks/vector_share_scaling.py"
SHARE = 8  # sub-envs per share
CONFIG: dict[str, Any] = {"num_humans": 20, "forecast": {"name": "gnn"}}
WARMUP = 30  # steps before timing (numba, torch, first resets)


def _actions(seed: int, n: int) -> np.ndarray:
    """``[1000, n, 2]`` random actions of one share."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (1000, n, 2)).astype(np.float32)


def _share(seed: int) -> BatchedForecastVectorEnv:
    torch.set_num_threads(1)
    envs = BatchedForecastVectorEnv(SHARE, config=CONFIG)
    envs.reset(seed=seed)
    return envs


def _run_alone(seed: int, steps: int, start_at: float, results: Any) -> None:
    """Build a share, wait until ``start_at`` (epoch s), step it; put env-steps/s in ``results``."""
    envs = _share(seed)
    actions = _actions(seed, SHARE)
    for i in range(WARMUP):
        envs.step(actions[i])
    time.sleep(max(0.0, start_at - time.time()))
    start = time.perf_counter()
    for i in range(steps):
        envs.step(actions[i % 1000])
    results.put(SHARE * steps / (time.perf_counter() - start))
    envs.close()


def side_by_side(processes: int, steps: int, seed: int) -> list[float]:
    """env-steps/s of each of ``processes`` shares stepping at the same time (one per process)."""
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    start_at = time.time() + 15.0  # after every process has built and warmed its share
    workers = [
        ctx.Process(target=_run_alone, args=(seed + 100 * k, steps, start_at, results))
        for k in range(processes)
    ]
    for worker in workers:
        worker.start()
    rates = [results.get(timeout=600) for _ in workers]
    for worker in workers:
        worker.join()
    return rates


def _timed_answer(envs: BatchedForecastVectorEnv, command: str, payload: Any) -> Any:
    """A share's answer to ``("step", actions)``, with the seconds it took where it ran."""
    start = time.perf_counter()
    result = envs.step(payload) if command == "step" else envs.reset(seed=payload)
    return result, time.perf_counter() - start


def _lockstep_worker(connection: Any, size: int, spin_s: float, seed: int) -> None:
    serve(
        connection,
        lambda: BatchedForecastVectorEnv(size, config=CONFIG),
        _timed_answer,
        spin_s,
        idle=BatchedForecastVectorEnv.prefetch_resets,
    )


def lockstep(steps: int, seed: int) -> dict[str, float]:
    """Two shares in lockstep: mean ms of share 0, share 1, the slower one and the whole step."""
    torch.set_num_threads(1)
    first = BatchedForecastVectorEnv(SHARE, config=CONFIG)
    pool = SharePool(
        [SHARE, SHARE],
        first,
        _timed_answer,
        _lockstep_worker,
        (seed,),
        context="spawn",
        local_share=True,
        spin_s=None,
        name="lockstep",
    )
    try:
        pool.send(0, ("reset", seed))
        pool.send(1, ("reset", seed + SHARE))
        pool.gather()
        actions = _actions(seed, 2 * SHARE)
        own, other, whole = [], [], []
        for i in range(WARMUP + steps):
            start = time.perf_counter()
            pool.send(0, ("step", actions[i % 1000, :SHARE]))
            pool.send(1, ("step", actions[i % 1000, SHARE:]))
            (_, t0), (_, t1) = pool.gather()
            if i >= WARMUP:
                whole.append(time.perf_counter() - start)
                own.append(t0)
                other.append(t1)
    finally:
        pool.close()
    a, b, w = (np.array(x) * 1e3 for x in (own, other, whole))
    return {
        "share0_ms": float(a.mean()),
        "share1_ms": float(b.mean()),
        "slower_ms": float(np.maximum(a, b).mean()),
        "step_ms": float(w.mean()),
        "env_steps_per_s": 2 * SHARE / float(w.mean()) * 1e3,
    }


def build_parser() -> Any:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--steps", type=int, default=300, help="timed steps per case and round")
    parser.add_argument("--repeats", type=int, default=3, help="alternating rounds")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out)
    alone, together, locked = [], [], []
    for round_ in range(args.repeats):
        alone.append(side_by_side(1, args.steps, round_)[0])
        together.append(side_by_side(2, args.steps, round_))
        locked.append(lockstep(args.steps, round_))
    pair_totals = [sum(rates) for rates in together]
    med = statistics.median
    rows = [
        ("one share of 8 alone", f"{med(alone):,.0f}", f"{SHARE / med(alone) * 1e3:.2f}"),
        (
            "two shares side by side (total)",
            f"{med(pair_totals):,.0f}",
            f"{2 * SHARE / med(pair_totals) * 1e3:.2f}",
        ),
        (
            "two shares in lockstep (ProcessBatchedVectorEnv's design)",
            f"{med(r['env_steps_per_s'] for r in locked):,.0f}",
            f"{med(r['step_ms'] for r in locked):.2f}",
        ),
    ]
    split = {key: med(r[key] for r in locked) for key in locked[0] if key != "env_steps_per_s"}
    load = uptime_load()
    table = "\n".join(
        [
            "| case | env-steps/s (median, all shares) | ms per step of one share (8 sub-envs) |",
            "|---|---|---|",
            *(f"| {a} | {b} | {c} |" for a, b, c in rows),
            "",
            "| lockstep step, mean ms | share 0 (this process) | share 1 (worker) | the slower "
            "of the two | whole step |",
            "|---|---|---|---|---|",
            f"| | {split['share0_ms']:.2f} | {split['share1_ms']:.2f} | "
            f"{split['slower_ms']:.2f} | {split['step_ms']:.2f} |",
        ]
    )
    command = command_line(SCRIPT)
    text = (
        f"# Two cores and the 16 x 20-human vector env\n\n`{command}` on {platform.machine()}, "
        f"{args.repeats} alternating rounds of {args.steps} steps per case; `uptime` load at the "
        f"end: {load}. A lockstep step waits for the slower share of each step, whose mean "
        "exceeds either share's own (a share's steps differ in cost); the whole step adds the "
        "messages. The worker runs its next step's autoresets right after its reply, outside its "
        "step time.\n\n"
        f"{table}\n"
    )
    atomic_write_text(out / "vector_share_scaling.md", text)
    atomic_write_json(
        out / "vector_share_scaling.json",
        {
            "benchmark": "vector_share_scaling",
            "command": command,
            "load": load,
            "alone": alone,
            "side_by_side": together,
            "lockstep": locked,
        },
    )
    print(text)
    print(f"wrote {out / 'vector_share_scaling.md'} and .json")


if __name__ == "__main__":
    run_script(main)
