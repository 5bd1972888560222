"""PPO rollout collection with the GNN forecaster at 20 humans: batched forecasts vs SB3's own.

Every row collects PPO rollouts (``collect_rollouts`` only, no gradient updates; the attention
extractor that ``crowdgeo policy train`` uses; CPU, 1 torch thread) from ``--n-envs`` copies of
``--env`` (default ``CrowdGeo-CrowdNavPP-v0``: 20 ORCA humans, 0.25 s steps, GNN forecasts every
0.4 s; ``--env CrowdGeo-v0 --humans 20``: 20 social-force humans, 0.4 s steps, a forecast every
step), one row after the other in one run, on the same seeds:

- SB3's ``DummyVecEnv`` (one forecaster forward pass per sub-env) and our
  ``BatchedForecastDummyVecEnv`` (one per step for all sub-envs), both in this process;
- with ``--workers W`` > 1 also SB3's ``SubprocVecEnv`` (one process per sub-env) and our
  ``BatchedForecastSubprocVecEnv`` (``W`` shares, one batched pass per share): as shipped (this
  process steps one share, waiting processes poll before they block) and as it was before that
  (``W`` worker processes, blocking waits).

Reported: env steps per second summed over the sub-envs, and each row's ratio to
``DummyVecEnv``. Worker processes only pay off on idle cores: run nothing else beside it.

Run: ``python benchmarks/policy_collect_speed.py`` (a minute or two). Prints a markdown table and
writes ``policy_collect_speed.json`` into ``--out`` (``--out docs/results`` to refresh the docs).
"""

from __future__ import annotations

import argparse
import functools
import os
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
from crowdnav_geo.io import atomic_write_json
from crowdnav_geo.policies.extractors import CrowdAttentionExtractor
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


def collect_rate(venv: Any, rollouts: int, n_steps: int) -> float:
    """Env steps/s of ``rollouts`` PPO rollout collections of ``n_steps`` per sub-env."""
    model = PPO(
        "MultiInputPolicy",
        venv,
        n_steps=n_steps,
        seed=0,
        device="cpu",
        policy_kwargs={"features_extractor_class": CrowdAttentionExtractor},
    )
    model._setup_learn(total_timesteps=10**9, callback=None)  # builds _last_obs (a reset)
    callback = CallbackList([])
    callback.init_callback(model)
    model.collect_rollouts(venv, callback, model.rollout_buffer, n_steps)  # warm-up
    start = time.perf_counter()
    for _ in range(rollouts):
        model.collect_rollouts(venv, callback, model.rollout_buffer, n_steps)
    elapsed = time.perf_counter() - start
    venv.close()
    return rollouts * n_steps * venv.num_envs / elapsed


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
    parser.add_argument("--rollouts", type=int, default=4, help="timed rollouts per side")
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
        makers += [
            (f"SB3 SubprocVecEnv ({n} processes)", lambda: SubprocVecEnv(factories, "spawn")),
            (
                f"BatchedForecastSubprocVecEnv ({args.workers} shares, one in this process)",
                lambda: BatchedForecastSubprocVecEnv(
                    n, args.workers, env_id=args.env, config=config
                ),
            ),
            (
                f"BatchedForecastSubprocVecEnv ({args.workers} worker processes, no polling)",
                lambda: BatchedForecastSubprocVecEnv(
                    n, args.workers, env_id=args.env, config=config, local_share=False, spin_s=0
                ),
            ),
        ]
    rows = []
    for name, maker in makers:
        venv = maker()
        venv.seed(0)
        rows.append((name, collect_rate(venv, args.rollouts, args.n_steps)))
    base = rows[0][1]
    humans = "" if args.humans is None else f", {args.humans} humans"
    title = f"PPO collection, {n} x {args.env}{humans} ({args.forecaster})"
    print(f"| {title} | env steps/s | vs DummyVecEnv |")
    print("|---|---|---|")
    for name, rate in rows:
        print(f"| {name} | {rate:,.0f} | {rate / base:.2f}x |")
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
            "cpu_count": os.cpu_count(),
            "load_average_1min": load,
            "crowdnav_geo": crowdnav_geo.__version__,
            "workers": args.workers,
            "results": [
                {"vec_env": name, "steps_per_s": rate, "ratio_to_dummy": rate / base}
                for name, rate in rows
            ],
            "ratio": rows[1][1] / base,
        },
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    run_script(main)
