"""What two cores allow at 20 humans with GNN forecasts: one env step's CPU, and the rates it caps.

Measured in one run, repetitions alternating (medians reported; a split into parts is the one of
the repetition with the median total):

1. Where an env step goes. One batched share (``BatchedForecastVectorEnv`` of ``--share``
   sub-envs, 20 social-force humans, a GNN forecast every 0.4 s step, random actions in [-1, 1],
   its autoresets included), each phase timed from inside: the world's steps (a reset's burn-in
   steps excluded), the forecasts (graphs, the compiled network, the forecast objects, for the
   stepped and the reset sub-envs in one batch), the resets (placement, bodies, burn-in), and the
   environment's own work (the rest: observations, rewards, metrics, infos, stacking). Its
   uninstrumented rate is timed apart.
2. The PPO policy's share. SB3 PPO's ``collect_rollouts`` (the attention extractor, CPU, 1
   torch thread) on a ``BatchedForecastDummyVecEnv`` of ``--ppo-envs`` sub-envs in this process,
   split into the env's ``step_wait`` and everything else (the policy's forward, the rollout
   buffer, SB3's bookkeeping).
3. Ceilings on two cores, from those figures, granting perfect parallelism with no waiting,
   no messages and no contention between the cores:

   - a vector env of two shares: twice one share's rate alone;
   - PPO collection: all of its CPU (the env's steps and the rest) spread over both cores,
     ``2 / (policy time + env time)`` per env step. (SB3's loop runs the policy while the shares
     wait; only a share in this process smaller than the worker's lets the worker's steps overlap
     the policy. With equal shares the bound is ``1 / (policy time + env time / 2)``, also given.)

   each beside the rate measured: ``ProcessBatchedVectorEnv`` of 2 shares of ``--share``, and PPO
   collection on ``BatchedForecastSubprocVecEnv`` with 2 shares (this process stepping one).

Run: ``python benchmarks/two_core_budget.py`` (about three minutes; nothing else running).
Prints markdown tables and writes ``two_core_budget.{md,json}`` into ``--out``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import torch
from _machine import uptime_load
from env_step_breakdown import timed
from env_step_speed import Case, vector_case
from policy_collect_speed import Collector

import crowdnav_geo
from crowdnav_geo.crowd.simulation import CrowdSimulation
from crowdnav_geo.envs.crowd_env import CrowdGeoEnv
from crowdnav_geo.envs.process_vector_env import ProcessBatchedVectorEnv
from crowdnav_geo.envs.sb3_subproc_vec_env import BatchedForecastSubprocVecEnv
from crowdnav_geo.envs.sb3_vec_env import BatchedForecastDummyVecEnv
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

CONFIG: dict[str, Any] = {"num_humans": 20, "forecast": {"name": "gnn"}}
#: The phases of a share's step, in the order reported.
PHASES = ("world steps", "forecasts", "resets", "environment's own work")
#: The targets these ceilings bound: the vector env (16 sub-envs) and PPO collection (8).
VECTOR_TARGET, PPO_TARGET = 3000, 2000


class PhaseClock:
    """Seconds spent in a share's world steps, forecasts and resets, timed from inside.

    Installs timing wrappers on the classes for as long as :meth:`installed` is active.
    """

    def __init__(self) -> None:
        self.seconds: Counter[str] = Counter()
        self._in_reset = False

    def _wrap(self, owner: Any, name: str, phase: str) -> Callable[[], None]:
        original = getattr(owner, name)
        clock = time.perf_counter

        def timed(*args: Any, **kwargs: Any) -> Any:
            if phase == "world steps" and self._in_reset:  # burn-in: counted with its reset
                return original(*args, **kwargs)
            resetting = phase == "resets"
            self._in_reset |= resetting
            start = clock()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[phase] += clock() - start
                if resetting:
                    self._in_reset = False

        setattr(owner, name, timed)
        return lambda: setattr(owner, name, original)

    @contextmanager
    def installed(self) -> Iterator[None]:
        """Time the phases while the block runs."""
        undo = [
            self._wrap(CrowdSimulation, "step", "world steps"),
            self._wrap(BatchedForecastVectorEnv, "_forecast", "forecasts"),
            self._wrap(CrowdGeoEnv, "_begin_episode", "resets"),
        ]
        try:
            yield
        finally:
            for restore in undo:
                restore()


def vector_rate(case: Case, steps: int) -> float:
    """Env steps/s of a vector case over ``steps`` vector steps (autoresets included)."""
    seconds, env_steps, _, _ = case(steps)
    return env_steps / seconds


def phase_split(case: Case, steps: int) -> dict[str, float]:
    """Microseconds per env step in each phase (and ``total``) over ``steps`` vector steps."""
    clock = PhaseClock()
    with clock.installed():
        total, env_steps, _, _ = case(steps)
    split = {phase: 1e6 * clock.seconds[phase] / env_steps for phase in PHASES[:3]}
    split[PHASES[3]] = 1e6 * (total - sum(clock.seconds.values())) / env_steps
    split["total"] = 1e6 * total / env_steps
    return split


def policy_split(collector: Collector, rollouts: int) -> dict[str, float]:
    """Microseconds per env step of the env's ``step_wait`` and of the rest of collection."""
    venv = collector.venv
    bucket = {"env": 0.0}
    original = venv.step_wait
    venv.step_wait = timed(original, bucket, "env")
    try:
        rate = collector.rate(rollouts)
    finally:
        venv.step_wait = original
    per_step = 1e6 / rate
    env = 1e6 * bucket["env"] / (rollouts * collector.n_steps * venv.num_envs)
    return {"env": env, "policy and SB3": per_step - env, "total": per_step}


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--repetitions", type=int, default=3, help="alternating repetitions")
    parser.add_argument("--share", type=int, default=8, help="sub-envs of one share")
    parser.add_argument("--ppo-envs", type=int, default=8, help="sub-envs of PPO collection")
    parser.add_argument("--steps", type=int, default=300, help="vector steps per timing")
    parser.add_argument(
        "--rollouts", type=int, default=2, help="PPO rollouts (128 steps) per timing"
    )
    return parser


def _median_row(rows: list[dict[str, float]]) -> dict[str, float]:
    """The repetition with the median ``total`` (its parts add up to it)."""
    return sorted(rows, key=lambda row: row["total"])[len(rows) // 2]


def report(results: dict[str, Any], command: str) -> str:
    """The markdown page of one run."""
    split, policy = results["phases_us"], results["ppo_us"]
    share, n = results["share"], results["ppo_envs"]
    lines = [
        "# What two cores allow at 20 humans with GNN forecasts",
        "",
        f"`{command}` on {results['machine']}, {results['repetitions']} alternating repetitions "
        f"(medians); `uptime` load at the end: {results['load']}.",
        "",
        f"| one share of {share} sub-envs, CPU per env step | us | share |",
        "|---|---|---|",
    ]
    for phase in PHASES:
        lines.append(f"| {phase} | {split[phase]:.0f} | {split[phase] / split['total']:.0%} |")
    lines += [
        f"| total (instrumented) | {split['total']:.0f} | 100% |",
        "",
        f"| PPO collection, {n} sub-envs in one process, per env step | us |",
        "|---|---|",
        f"| the env's step_wait | {policy['env']:.0f} |",
        f"| the policy's forward, the buffer, SB3's bookkeeping | {policy['policy and SB3']:.0f} |",
        "",
        "A ceiling grants perfect parallelism: no waiting, no messages, no contention between "
        "the cores. A target above its ceiling cannot be met by spreading the work better, only "
        "by making each env step cheaper. The last columns give the share of its ceiling that "
        "was measured, and the CPU per env step on one core (half of all the work) now and what "
        "the target needs.",
        "",
        "| work | measured on 2 cores, env-steps/s | ceiling on 2 cores | target | "
        "ceiling >= target | measured / ceiling | us per env step and core: now / needed |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in results["rows"]:
        verdict = "yes" if row["ceiling"] >= row["target"] else "**no**"
        lines.append(
            f"| {row['work']} | {row['measured']:,.0f} | {row['ceiling']:,.0f} "
            f"({row['ceiling_is']}) | >= {row['target']:,} | {verdict} | "
            f"{row['measured'] / row['ceiling']:.0%} | "
            f"{1e6 / row['ceiling']:.0f} / {1e6 / row['target']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    args = build_parser().parse_args()
    folder = output_folder(args.out)
    command = command_line("benchmarks/two_core_budget.py")
    torch.set_num_threads(1)
    share = BatchedForecastVectorEnv(args.share, config=CONFIG)
    vector = ProcessBatchedVectorEnv(2 * args.share, num_workers=2, config=CONFIG)
    share_case, vector_env_case = vector_case(share), vector_case(vector)  # (they reset)
    share_case(10), vector_env_case(10)  # warm-up
    single = BatchedForecastDummyVecEnv(args.ppo_envs, config=CONFIG)
    single.seed(0)
    collector = Collector(single, n_steps=128)
    two_shares = BatchedForecastSubprocVecEnv(args.ppo_envs, 2, config=CONFIG)
    two_shares.seed(0)
    ppo = Collector(two_shares, n_steps=128)
    alone, splits, policies, vector_rates, ppo_rates = [], [], [], [], []
    try:
        for _ in range(args.repetitions):
            alone.append(vector_rate(share_case, args.steps))
            splits.append(phase_split(share_case, args.steps))
            vector_rates.append(vector_rate(vector_env_case, args.steps))
            policies.append(policy_split(collector, args.rollouts))
            ppo_rates.append(ppo.rate(args.rollouts))
    finally:
        for closable in (share, vector, single, two_shares):
            closable.close()
    split, policy = _median_row(splits), _median_row(policies)
    n = args.ppo_envs
    ppo_ceiling = 2e6 / (policy["policy and SB3"] + policy["env"])
    equal_shares = 1e6 / (policy["policy and SB3"] + policy["env"] / 2)
    rows = [
        {
            "work": f"vector env, {2 * args.share} x 20 humans, gnn (ProcessBatchedVectorEnv)",
            "measured": statistics.median(vector_rates),
            "ceiling": 2 * statistics.median(alone),
            "ceiling_is": f"twice one share of {args.share} alone: {statistics.median(alone):,.0f}",
            "target": VECTOR_TARGET,
        },
        {
            "work": f"PPO collection, {n} x 20 humans, gnn (BatchedForecastSubprocVecEnv)",
            "measured": statistics.median(ppo_rates),
            "ceiling": ppo_ceiling,
            "ceiling_is": "all its CPU over both cores; with the policy serial and equal "
            f"shares {equal_shares:,.0f}",
            "target": PPO_TARGET,
        },
    ]
    results = {
        "benchmark": "two_core_budget",
        "command": command,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, 1 torch thread",
        "crowdnav_geo": crowdnav_geo.__version__,
        "repetitions": args.repetitions,
        "share": args.share,
        "ppo_envs": n,
        "phases_us": split,
        "ppo_us": policy,
        "phase_runs_us": splits,
        "ppo_runs_us": policies,
        "share_alone_runs": alone,
        "vector_runs": vector_rates,
        "ppo_runs": ppo_rates,
        "rows": rows,
        "load": uptime_load(),
    }
    page = report(results, command)
    print(page)
    atomic_write_json(folder / "two_core_budget.json", results)
    atomic_write_text(folder / "two_core_budget.md", page)
    print(f"wrote {folder / 'two_core_budget.md'}")


if __name__ == "__main__":
    run_script(main)
