"""Scale-out: Ray's overhead over local processes, 1 vs 2 Ray workers, and RL env workers.

Three measurements in one run, each side by side with its reference:

1. Overhead: a tiny forecaster table (2 epochs, 2 splits, 2 graphs: 4 trials) on the local
   backend (2 processes) and on a local Ray instance with 2 CPUs that is already up (its start
   is timed apart). Overhead = Ray's wall time - local wall time.
2. Workers: the same kind of trials (4 per ``--worker-seeds``, ``--worker-epochs`` epochs)
   on a Ray cluster of one 1-CPU node (``ray start --head --num-cpus 1``), then with a second
   1-CPU node joined (``ray start --address ...``): trials per hour with 2 workers / with 1.
   Trials on the second node run in its temp folder and send their files back.
3. RL env workers: PPO steps/s (incl. updates) on 2 copies of CrowdGeo-v0 in SB3's
   ``DummyVecEnv`` (1 process) vs ``SubprocVecEnv`` (2 env worker processes), and raw env
   steps/s of ``ProcessBatchedVectorEnv`` (8 sub-envs) with 1 vs 2 worker processes.

Machine load (``uptime``) is recorded before and after each part: on a shared machine the
ratios are lower bounds of what free cores give. Needs the ETH/UCY data (``CROWDGEO_DATA``)
and the ray extra. Run: ``nice -n 10 python benchmarks/scaleout.py`` (a few minutes); writes
``scaleout.json`` and ``scaleout.md`` into ``--out`` (``--out docs/results`` to refresh them).
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

import crowdnav_geo
from crowdnav_geo.forecast.table import row_by_key, table_trials
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scaleout import Trial, run_trials
from crowdnav_geo.scaleout.ray_backend import require_ray, start_local
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

ROWS = (row_by_key("complete-inverse"), row_by_key("view-inverse"))
PARTS = ("overhead", "workers", "rl")
SPLITS = ("eth", "hotel")


def load() -> str:
    """``uptime``'s load averages (1, 5, 15 min)."""
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f}, {five:.2f}, {fifteen:.2f}"


def forecast_trials(folder: Path, epochs: int, seeds: Sequence[int]) -> list[Trial]:
    """The tiny table's trials (both rows on both splits for every seed) under ``folder``."""
    specs = table_trials(folder, ROWS, SPLITS, epochs, list(seeds))
    return [Trial(s.key, s.func, s.kwargs, s.output_dir) for s in specs]


def timed(run: Callable[[], Any]) -> float:
    start = time.perf_counter()
    run()
    return time.perf_counter() - start


def overhead(scratch: Path) -> dict[str, Any]:
    """Part 1: the tiny table on local processes and on an already started Ray instance."""
    ray = require_ray()
    before = load()
    local_s = timed(
        lambda: run_trials(forecast_trials(scratch / "local", 2, [0]), jobs=2, progress=False)
    )
    start_s = timed(lambda: start_local(2, log_to_driver=False))
    ray_s = timed(
        lambda: run_trials(forecast_trials(scratch / "ray", 2, [0]), "ray", progress=False)
    )
    ray.shutdown()
    return {
        "trials": 4,
        "local_s": local_s,
        "ray_start_s": start_s,
        "ray_s": ray_s,
        "overhead_s": ray_s - local_s,
        "load_before": before,
        "load_after": load(),
    }


def _ray_node(args: list[str], env: dict[str, str]) -> subprocess.Popen[bytes]:
    """``ray start ... --block`` as a child: terminating it stops that node's processes."""
    ray_cli = str(Path(sys.executable).with_name("ray"))
    return subprocess.Popen(
        [ray_cli, "start", "--block", "--disable-usage-stats", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _wait_for_cpus(address: str, cpus: int, timeout: float = 180.0) -> None:
    """Connect to ``address`` (retrying until it is up) and wait for ``cpus`` CPUs in it."""
    ray = require_ray()
    deadline = time.monotonic() + timeout
    while True:
        try:
            ray.init(address=address, log_to_driver=False)
            break
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(1.0)
    while ray.cluster_resources().get("CPU", 0) < cpus:
        if time.monotonic() > deadline:
            raise RuntimeError(f"the cluster at {address} has no {cpus} CPUs after {timeout} s")
        time.sleep(0.5)


def workers(scratch: Path, seeds: int, epochs: int) -> dict[str, Any]:
    """Part 2: trials per hour on one 1-CPU Ray node, then on two (4 trials per seed)."""
    ray = require_ray()
    with socket.socket() as probe:  # a free port on this machine for the head
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"127.0.0.1:{port}"
    # every node and the driver use the token; workers at this script's priority, as in part 1
    env = dict(os.environ, RAY_AUTH_MODE="token", RAY_worker_niceness="0")
    head = _ray_node(["--head", f"--port={port}", "--num-cpus=1", "--include-dashboard=false"], env)
    nodes = [head]
    rates: dict[str, Any] = {}
    try:
        for count in (1, 2):
            if count == 2:
                nodes.append(_ray_node([f"--address={address}", "--num-cpus=1"], env))
            _wait_for_cpus(address, count)
            batch = forecast_trials(scratch / f"workers{count}", epochs, range(seeds))
            nodes_alive = sum(1 for n in ray.nodes() if n["Alive"])
            before = load()
            wall = timed(lambda b=batch: run_trials(b, "ray", address, progress=False))
            ray.shutdown()
            rates[str(count)] = {
                "nodes": nodes_alive,
                "trials": len(batch),
                "wall_s": wall,
                "trials_per_hour": len(batch) / wall * 3600,
                "load_before": before,
                "load_after": load(),
            }
    finally:
        if ray.is_initialized():
            ray.shutdown()
        for node in reversed(nodes):
            node.terminate()
            node.wait(timeout=60)
    return {
        "epochs": epochs,
        "per_workers": rates,
        "speedup": rates["2"]["trials_per_hour"] / rates["1"]["trials_per_hour"],
    }


def ppo_rate(venv: Any, steps: int) -> float:
    from stable_baselines3 import PPO

    model = PPO("MultiInputPolicy", venv, n_steps=128, batch_size=128, n_epochs=1, seed=0)
    model.learn(total_timesteps=256)  # warm-up
    rate = steps / timed(lambda: model.learn(total_timesteps=steps, reset_num_timesteps=False))
    venv.close()
    return rate


def env_rate(num_workers: int, steps: int) -> float:
    from crowdnav_geo.envs.process_vector_env import ProcessBatchedVectorEnv

    envs = ProcessBatchedVectorEnv(8, num_workers=num_workers, config={"num_humans": 10})
    envs.reset(seed=0)
    action = np.zeros(envs.action_space.shape, dtype=envs.action_space.dtype)

    def run() -> None:
        for _ in range(steps):
            envs.step(action)

    rate = steps * envs.num_envs / timed(run)
    envs.close()
    return rate


def rl(ppo_steps: int, env_steps: int) -> dict[str, Any]:
    """Part 3: SB3 PPO with 1 vs 2 env worker processes; the batched process env, 1 vs 2."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    def make() -> Any:
        import crowdnav_geo.registration  # noqa: F401  (registers CrowdGeo-v0 in the worker)

        return gym.make("CrowdGeo-v0", config={"num_humans": 10})

    before = load()
    dummy = ppo_rate(DummyVecEnv([make, make]), ppo_steps)
    subproc = ppo_rate(SubprocVecEnv([make, make], start_method="forkserver"), ppo_steps)
    batched = {str(w): env_rate(w, env_steps) for w in (1, 2)}
    return {
        "ppo_steps": ppo_steps,
        "ppo_steps_per_s": {"DummyVecEnv (1 process)": dummy, "SubprocVecEnv (2 workers)": subproc},
        "ppo_speedup": subproc / dummy,
        "env_steps": env_steps,
        "batched_env_steps_per_s": batched,
        "batched_speedup": batched["2"] / batched["1"],
        "load_before": before,
        "load_after": load(),
    }


def markdown(results: dict[str, Any]) -> str:
    over, work, learn = results["overhead"], results["workers"], results["rl"]
    one, two = work["per_workers"]["1"], work["per_workers"]["2"]
    ppo = learn["ppo_steps_per_s"]
    lines = [
        "# Scale-out benchmark",
        "",
        f"`{results['command']}` on {results['machine']}; load averages (1/5/15 min) beside each",
        "part. Other work shared the cores, so the ratios are lower bounds of free cores.",
        "",
        "## Ray overhead over local processes (tiny table: 2 epochs, 2 splits, 2 graphs)",
        "",
        "| backend | trials | wall [s] | load before -> after |",
        "|---|---|---|---|",
        f"| local (2 processes) | {over['trials']} | {over['local_s']:.1f} | "
        f"{over['load_before']} -> |",
        f"| Ray, local instance with 2 CPUs, already up | {over['trials']} | "
        f"{over['ray_s']:.1f} | -> {over['load_after']} |",
        "",
        f"Overhead: **{over['overhead_s']:+.1f} s** (target <= 15 s); starting the Ray instance "
        f"took {over['ray_start_s']:.1f} s more.",
        "",
        f"## Ray workers: one 1-CPU node vs two ({work['epochs']}-epoch table trials)",
        "",
        "| workers | trials | wall [s] | trials / hour | load before -> after |",
        "|---|---|---|---|---|",
    ]
    for count, row in (("1", one), ("2", two)):
        lines.append(
            f"| {count} | {row['trials']} | {row['wall_s']:.1f} | {row['trials_per_hour']:.0f} | "
            f"{row['load_before']} -> {row['load_after']} |"
        )
    lines += [
        "",
        f"Two workers / one: **{work['speedup']:.2f}x** trials per hour (target >= 1.8x).",
        "",
        "## RL env workers (CrowdGeo-v0, 10 humans, GNN forecaster)",
        "",
        "| setup | steps/s |",
        "|---|---|",
    ]
    for name, rate in ppo.items():
        lines.append(f"| PPO on 2 envs, {name} | {rate:.0f} |")
    for count, rate in learn["batched_env_steps_per_s"].items():
        lines.append(
            f"| ProcessBatchedVectorEnv, 8 envs, {count} worker(s), env steps only | {rate:.0f} |"
        )
    lines += [
        "",
        f"PPO 2 workers / 1: {learn['ppo_speedup']:.2f}x; batched env 2 workers / 1: "
        f"{learn['batched_speedup']:.2f}x (load {learn['load_before']} -> "
        f"{learn['load_after']}).",
        "",
    ]
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument(
        "--worker-seeds", type=int, default=2, help="training seeds of part 2 (4 trials each)"
    )
    parser.add_argument("--worker-epochs", type=int, default=5, help="epochs of those trials")
    parser.add_argument("--ppo-steps", type=int, default=2048, help="timed PPO steps")
    parser.add_argument("--env-steps", type=int, default=200, help="timed batched env steps")
    parser.add_argument(
        "--parts",
        nargs="+",
        default=list(PARTS),
        choices=PARTS,
        help="which parts to run (a partial run prints but writes no results)",
    )
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out)
    # token authentication for the part-2 cluster; Ray reads it when first imported
    os.environ["RAY_AUTH_MODE"] = "token"
    torch.set_num_threads(1)
    scratch = Path(tempfile.mkdtemp(prefix="crowdgeo-scaleout-"))
    parts: dict[str, Callable[[], dict[str, Any]]] = {
        "overhead": lambda: overhead(scratch),
        "workers": lambda: workers(scratch, args.worker_seeds, args.worker_epochs),
        "rl": lambda: rl(args.ppo_steps, args.env_steps),
    }
    results: dict[str, Any] = {
        "benchmark": "scaleout",
        "command": command_line("benchmarks/scaleout.py"),
        "crowdnav_geo": crowdnav_geo.__version__,
        "ray": require_ray().__version__,
        "machine": f"{os.cpu_count()} cores",
    }
    try:
        for name in args.parts:
            results[name] = parts[name]()
            print(name, results[name], flush=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if set(args.parts) != set(PARTS):
        return
    text = markdown(results)
    atomic_write_json(out / "scaleout.json", results)
    atomic_write_text(out / "scaleout.md", text)
    print(text)
    print(f"wrote {out / 'scaleout.json'} and {out / 'scaleout.md'}")


if __name__ == "__main__":
    run_script(main)
