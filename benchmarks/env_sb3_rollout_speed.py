"""PPO training throughput with the GNN forecaster in the loop: batched vs one-env-at-a-time.

Both runs train PPO (``MultiInputPolicy``, CPU, 1 torch thread) for the same number of steps on
``n_envs`` copies of CrowdGeo-v0 (10 humans, GNN forecast every 0.4 s step): once with SB3's
``DummyVecEnv`` (one forward pass per sub-env per step) and once with
``BatchedForecastDummyVecEnv`` (one forward pass per step). The timing includes PPO's updates.

Run: ``python benchmarks/env_sb3_rollout_speed.py`` (about a minute). Prints a markdown table and
writes ``env_sb3_rollout_speed.json`` into ``--out`` (``--out docs/results`` to refresh the docs).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import crowdnav_geo
from crowdnav_geo.envs.sb3_vec_env import BatchedForecastDummyVecEnv
from crowdnav_geo.io import atomic_write_json
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


def timed_learn(venv: object, steps: int) -> float:
    model = PPO(
        "MultiInputPolicy", venv, n_steps=128, batch_size=256, n_epochs=1, seed=0, device="cpu"
    )
    model.learn(total_timesteps=256)  # warm-up
    start = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--n-envs", type=int, default=8, help="sub-envs of both vector envs")
    parser.add_argument("--steps", type=int, default=8192, help="timed PPO environment steps")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out) / "env_sb3_rollout_speed.json"
    torch.set_num_threads(1)
    config = {"num_humans": 10}
    n = args.n_envs
    plain = DummyVecEnv([lambda: gym.make("CrowdGeo-v0", config=config) for _ in range(n)])
    rows = [
        ("SB3 DummyVecEnv", timed_learn(plain, args.steps)),
        (
            "BatchedForecastDummyVecEnv",
            timed_learn(BatchedForecastDummyVecEnv(n, config=config), args.steps),
        ),
    ]
    print(f"| PPO on {n} x CrowdGeo-v0 (10 humans, gnn) | env steps/s incl. updates |")
    print("|---|---|")
    for name, rate in rows:
        print(f"| {name} | {rate:,.0f} |")
    atomic_write_json(
        out,
        {
            "benchmark": "env_sb3_rollout_speed",
            "command": command_line("benchmarks/env_sb3_rollout_speed.py"),
            "n_envs": n,
            "steps": args.steps,
            "crowdnav_geo": crowdnav_geo.__version__,
            "results": [{"vec_env": name, "steps_per_s": rate} for name, rate in rows],
        },
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    run_script(main)
