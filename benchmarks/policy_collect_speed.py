"""PPO rollout collection with the GNN forecaster at 20 humans: batched forecasts vs SB3's own.

Every row collects PPO rollouts (``collect_rollouts`` only, no gradient updates; the attention
extractor that ``crowdgeo policy train`` uses; CPU, 1 torch thread) from ``--n-envs`` copies of
``--env`` (default ``CrowdGeo-CrowdNavPP-v0``: 20 ORCA humans, 0.25 s steps, GNN forecasts every
0.4 s; ``--env CrowdGeo-v0 --humans 20``: 20 social-force humans, 0.4 s steps, a forecast every
step), on the same seeds, in ``--repetitions`` alternating rounds over the rows (medians and
ranges reported: this machine's speed drifts by tens of percent within minutes):

- SB3's ``DummyVecEnv`` (one forecaster forward pass per sub-env) and our
  ``BatchedForecastDummyVecEnv`` (one per step for all sub-envs), both in this process;
- with ``--workers W`` > 1 also SB3's ``SubprocVecEnv`` (one process per sub-env) and our
  ``BatchedForecastSubprocVecEnv`` (``W`` shares, one batched pass per share): as shipped (this
  process steps one share, waiting processes poll before they block), with this process's share
  one sub-env lighter (it also runs the policy between steps), and as it was before that (``W``
  worker processes, blocking waits).

Reported: env steps per second summed over the sub-envs, and each row's ratio to
``DummyVecEnv``. Worker processes only pay off on idle cores: run nothing else beside it.

Run: ``python benchmarks/policy_collect_speed.py`` (a few minutes). Prints a markdown table and
writes ``policy_collect_speed.json`` into ``--out`` (``--out docs/results`` to refresh the docs).
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import time
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import crowdnav_geo
from crowdnav_geo.envs.sb3_subproc_vec_env import BatchedForecastSubprocVecEnv
from crowdnav_geo.envs.sb3_vec_env import BatchedForecastDummyVecEnv
from crowdnav_geo.envs.vector_env import split_shares
from crowdnav_geo.io import atomic_write_json
from crowdnav_geo.policies.extractors import CrowdAttentionExtractor
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


class Collector:
    """A PPO model on ``venv`` whose rollout collections can be timed again and again."""

    def __init__(self, venv: Any, n_steps: int) -> None:
        self.venv = venv
        self.n_steps = n_steps
        self.model = PPO(
            "MultiInputPolicy",
            venv,
            n_steps=n_steps,
            seed=0,
            device="cpu",
            policy_kwargs={"features_extractor_class": CrowdAttentionExtractor},
        )
        self.model._setup_learn(total_timesteps=10**9, callback=None)  # builds _last_obs
        self.callback = CallbackList([])
        self.callback.init_callback(self.model)
        self.rate(1)  # warm-up

    def rate(self, rollouts: int) -> float:
        """Env steps/s over ``rollouts`` rollout collections of ``n_steps`` per sub-env."""
        model = self.model
        start = time.perf_counter()
        for _ in range(rollouts):
            model.collect_rollouts(self.venv, self.callback, model.rollout_buffer, self.n_steps)
        elapsed = time.perf_counter() - start
        return rollouts * self.n_steps * self.venv.num_envs / elapsed

    def close(self) -> None:
        """Close the vector env (and its worker processes)."""
        self.venv.close()


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--env", default="CrowdGeo-CrowdNavPP-v0", help="environment id")
    parser.add_argument("--forecaster", default="gnn", help="forecaster in the loop")
    parser.add_argument(
        "--humans", type=int, default=None, help="num_humans override (default: the env's own)"
    )
    parser.add_argument("--n-envs", type=int, default=8, help="sub-envs of both vector envs")
    parser.add_argument("--n-steps", type=int, default=128, help="rollout length per sub-env")
    parser.add_argument(
        "--rollouts", type=int, default=2, help="timed rollouts per row and repetition"
    )
    parser.add_argument(
        "--repetitions",
        type=int,
        default=5,
        help="alternating repetitions over the rows (medians reported)",
    )
    parser.add_argument(
        "--workers", type=int, default=2, help="processes of the worker rows (1: skip them)"
    )
    return parser


def make_env(env_id: str, config: dict[str, Any]) -> Any:
    """One sub-env (a module-level factory, so SB3's SubprocVecEnv can send it to a process)."""
    import crowdnav_geo  # noqa: F401  (registers the ids in a fresh process)

    return gym.make(env_id, config=config)


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out) / "policy_collect_speed.json"
    torch.set_num_threads(1)
    config: dict[str, Any] = {"forecast": {"name": args.forecaster}}
    if args.humans is not None:
        config["num_humans"] = args.humans
    n = args.n_envs
    factories = [functools.partial(make_env, args.env, config) for _ in range(n)]
    makers: list[tuple[str, Any]] = [
        ("SB3 DummyVecEnv", lambda: DummyVecEnv(factories)),
        (
            "BatchedForecastDummyVecEnv",
            lambda: BatchedForecastDummyVecEnv(n, env_id=args.env, config=config),
        ),
    ]
    if args.workers > 1:
        w = args.workers
        local = max(1, n // w - 1)  # the share this process steps, one sub-env lighter
        rest = split_shares(n - local, w - 1)
        makers += [
            (f"SB3 SubprocVecEnv ({n} processes)", lambda: SubprocVecEnv(factories, "spawn")),
            (
                f"BatchedForecastSubprocVecEnv ({w} shares, one in this process)",
                lambda: BatchedForecastSubprocVecEnv(n, w, env_id=args.env, config=config),
            ),
            (
                f"BatchedForecastSubprocVecEnv ({w} shares, {local} sub-envs in this process)",
                lambda: BatchedForecastSubprocVecEnv(
                    n, w, env_id=args.env, config=config, share_sizes=[local, *rest]
                ),
            ),
            (
                f"BatchedForecastSubprocVecEnv ({w} worker processes, no polling)",
                lambda: BatchedForecastSubprocVecEnv(
                    n, w, env_id=args.env, config=config, local_share=False, spin_s=0
                ),
            ),
        ]
    collectors = []
    for _, maker in makers:
        venv = maker()
        venv.seed(0)
        collectors.append(Collector(venv, args.n_steps))
    rates: list[list[float]] = [[] for _ in makers]
    try:
        for _ in range(args.repetitions):
            for k, collector in enumerate(collectors):
                rates[k].append(collector.rate(args.rollouts))
    finally:
        for collector in collectors:
            collector.close()
    rows = [(name, statistics.median(r), r) for (name, _), r in zip(makers, rates, strict=True)]
    base = rows[0][1]
    humans = "" if args.humans is None else f", {args.humans} humans"
    title = f"PPO collection, {n} x {args.env}{humans} ({args.forecaster})"
    print(f"| {title} | env steps/s (median) | range | vs DummyVecEnv |")
    print("|---|---|---|---|")
    for name, rate, runs in rows:
        print(f"| {name} | {rate:,.0f} | {min(runs):,.0f}-{max(runs):,.0f} | {rate / base:.2f}x |")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    atomic_write_json(
        out,
        {
            "benchmark": "policy_collect_speed",
            "command": command_line("benchmarks/policy_collect_speed.py"),
            "env_id": args.env,
            "forecaster": args.forecaster,
            "num_humans": args.humans,
            "n_envs": n,
            "steps_per_rollout": args.n_steps,
            "rollouts": args.rollouts,
            "repetitions": args.repetitions,
            "cpu_count": os.cpu_count(),
            "load_average_1min": load,
            "crowdnav_geo": crowdnav_geo.__version__,
            "workers": args.workers,
            "results": [
                {
                    "vec_env": name,
                    "steps_per_s": rate,
                    "runs": runs,
                    "ratio_to_dummy": rate / base,
                }
                for name, rate, runs in rows
            ],
            "ratio": rows[1][1] / base,
        },
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    run_script(main)
