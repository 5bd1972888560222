"""Steps per second of a social-force circle-crossing crowd, side by side with PySocialForce.

Both simulators get the same pedestrians (spawns, goals, initial velocities from our circle-crossing
generator) and the same 0.4 s step; pedestrians stop at their goals in both. Runs alternate between
the two simulators and the median per-step time is reported. A second part runs our simulator for
``--memory-steps`` steps (default 100,000; ``--memory-steps 1000000`` is the long check), starting
a new episode (``reset`` with a new seed) every ``--memory-reset-every`` steps (default 50, an
episode of 20 s), and reports the growth of the resident set size.

    python benchmarks/sim_speed.py            # ~1-2 min; writes sim_speed.{md,json} into --out
    python benchmarks/sim_speed.py --memory-steps 1000000
    python benchmarks/sim_speed.py --memory-only --memory-steps 1000000   # no PySocialForce

Needs the ``bench`` extra (``pip install 'crowdnav-geo[bench]'``) for PySocialForce.
"""

from __future__ import annotations

import argparse
import gc
import logging
import platform
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from crowdnav_geo.crowd import CrowdSimulation
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import (
    command_line,
    import_pysocialforce,
    output_folder,
    run_script,
    script_parser,
)

SIZES = (5, 20, 100, 200)
STEP_S = 0.4  # [s] control step of both simulators
RUN_STEPS = 50  # steps per timed run (20 s: the crossing, the jam in the middle, the arrival)

PSF_SCENE = """
[scene]
enable_group = false
agent_radius = 0.35
step_width = 0.4
max_speed_multiplier = 1.3
tau = 0.5
resolution = 10
"""


def circle_size(num_humans: int) -> dict[str, float]:
    """Circle radius and spawn noise with room for ``num_humans`` (CrowdNav's 4 m up to 20)."""
    return {
        "circle_radius": 4.0 * max(1.0, float(np.sqrt(num_humans / 20))),
        "spawn_noise": 0.5 * max(1.0, num_humans / 40),
    }


#: preset -> CrowdConfig timing overrides. "default": 0.1 s physics sub-steps, social force on
#: every sub-step. "coarse": 0.2 s sub-steps, social force once per 0.4 s step like
#: PySocialForce (faster, but fast head-on pairs can overlap or pass through each other; see
#: crowd/simulation.py).
PRESETS: dict[str, dict[str, int]] = {
    "default": {},
    "coarse": {"physics_substeps": 2, "force_updates": 1},
}


def make_ours(num_humans: int, num_robots: int, backend: str, preset: str) -> CrowdSimulation:
    return CrowdSimulation(
        {
            "num_humans": num_humans,
            "num_robots": num_robots,
            "new_goal_on_arrival": False,
            "layout": circle_size(num_humans),
            "social_force": {"backend": backend},
            **PRESETS[preset],
        }
    )


def initial_state(sim: CrowdSimulation) -> np.ndarray:
    """PySocialForce state ``[N, 6]`` (x, y, vx, vy, gx, gy): walking at the desired speed."""
    layout = sim.layout
    direction = layout.human_goals - layout.human_starts
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    speeds = sim._behavior.preferred_speeds  # drawn by our reset from the same rng
    return np.column_stack(
        [layout.human_starts, direction * speeds[:, None], layout.human_goals]
    ).astype(np.float64)


def timed(function: Callable[[], None]) -> float:
    """Seconds ``function`` takes, with the garbage collector paused as ``timeit`` does."""
    gc.collect()
    gc.disable()
    try:
        start = time.perf_counter()
        function()
        return time.perf_counter() - start
    finally:
        gc.enable()


def time_ours(sim: CrowdSimulation, seed: int, steps: int) -> float:
    sim.reset(np.random.default_rng(seed))
    command = np.zeros((sim.num_robots, 2))

    def run() -> None:
        for _ in range(steps):
            sim.step(command)

    return timed(run) / steps


def time_psf(state: np.ndarray, config_file: str, steps: int) -> float:
    pysocialforce = import_pysocialforce()  # without its file.log in the current folder
    simulator = pysocialforce.Simulator(
        state.copy(), groups=None, obstacles=None, config_file=config_file
    )

    def run() -> None:
        for _ in range(steps):
            simulator.step_once()

    return timed(run) / steps


def speed_table(budget_s: float, backend: str) -> list[dict[str, float]]:
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as handle:
        handle.write(PSF_SCENE)
        config_file = handle.name
    rows = []
    for num_humans in SIZES:
        sims = {name: make_ours(num_humans, 0, backend, name) for name in PRESETS}
        sims["default"].reset(np.random.default_rng(0))
        state = initial_state(sims["default"])
        for sim in sims.values():
            time_ours(sim, 0, 5)  # warm-up (numba kernel, caches)
        time_psf(state, config_file, 3)
        ours: dict[str, list[float]] = {name: [] for name in PRESETS}
        theirs: list[float] = []
        started = time.perf_counter()
        while len(theirs) < 3 or time.perf_counter() - started < budget_s:
            for name, sim in sims.items():
                ours[name].append(time_ours(sim, 0, RUN_STEPS))
            theirs.append(time_psf(state, config_file, RUN_STEPS))
            if len(theirs) >= 25:
                break
        theirs_s = statistics.median(theirs)
        row: dict[str, float] = {
            "humans": num_humans,
            "pysocialforce_steps_per_s": 1.0 / theirs_s,
            "pysocialforce_best_steps_per_s": 1.0 / min(theirs),
            "runs": len(theirs),
        }
        for name in PRESETS:
            ours_s = statistics.median(ours[name])
            row[f"{name}_steps_per_s"] = 1.0 / ours_s
            row[f"{name}_us_per_step"] = ours_s * 1e6
            row[f"{name}_ratio"] = theirs_s / ours_s
            # best-of-runs: the least disturbed run of each (a shared machine adds noise)
            row[f"{name}_best_steps_per_s"] = 1.0 / min(ours[name])
            row[f"{name}_best_ratio"] = min(theirs) / min(ours[name])
        robot = make_ours(num_humans, 1, backend, "default")
        row["default_with_robot_us_per_step"] = 1e6 * statistics.median(
            time_ours(robot, 0, RUN_STEPS) for _ in range(3)
        )
        rows.append(row)
        print(
            f"| {num_humans} | {row['default_steps_per_s']:,.0f} "
            f"| {row['coarse_steps_per_s']:,.0f} "
            f"| {row['pysocialforce_steps_per_s']:,.0f} | {row['default_ratio']:.1f}x "
            f"| {row['coarse_ratio']:.1f}x |",
            flush=True,
        )
    Path(config_file).unlink()
    return rows


def rss_mib() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def memory_run(steps: int, backend: str, reset_every: int = 50) -> dict[str, float]:
    """Resident set size while our 5-pedestrian circle crossing (1 robot) runs ``steps`` steps.

    A new episode (``reset`` with the next seed) starts every ``reset_every`` steps (0: never), so
    what each episode allocates (the pymunk world, its buffers, the history) is measured too.
    """
    sim = CrowdSimulation(
        {"num_humans": 5, "new_goal_on_arrival": True, "social_force": {"backend": backend}}
    )
    sim.reset(np.random.default_rng(0))
    command = np.array([[0.0, 0.0]])
    for _ in range(1000):  # let caches and allocators settle first
        sim.step(command)
        sim.history.last(8)
    start = rss_mib()
    samples = [start]
    chunk = max(steps // 10, 1)
    episodes = 0
    began = time.perf_counter()
    for k in range(steps):
        if reset_every and k % reset_every == 0:
            episodes += 1
            sim.reset(np.random.default_rng(episodes))
        sim.step(command)
        sim.history.last(8)
        if (k + 1) % chunk == 0:
            samples.append(rss_mib())
    elapsed = time.perf_counter() - began
    return {
        "steps": steps,
        "episodes": episodes,
        "reset_every": reset_every,
        "rss_start_mib": start,
        "rss_end_mib": samples[-1],
        "rss_growth_mib": samples[-1] - start,
        "rss_samples_mib": samples,
        "steps_per_s": steps / elapsed,
    }


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--budget", type=float, default=6.0, help="seconds of timing per size")
    parser.add_argument(
        "--memory-steps", type=int, default=100_000, help="steps of the memory check"
    )
    parser.add_argument(
        "--memory-reset-every",
        type=int,
        default=50,
        help="steps per episode of the memory check (a reset with a new seed); 0: never",
    )
    parser.add_argument(
        "--memory-only",
        action="store_true",
        help="run only the memory check (no PySocialForce timing; no bench extra needed)",
    )
    parser.add_argument(
        "--backend",
        default="auto",
        choices=["auto", "numpy", "numba"],
        help="social-force backend of our simulator",
    )
    return parser


def memory_line(memory: dict[str, float]) -> str:
    """One sentence of the memory check's result."""
    episodes = (
        f"{memory['episodes']:,} episodes of {memory['reset_every']} steps"
        if memory["reset_every"]
        else "one episode"
    )
    return (
        f"{memory['steps']:,} steps of 5 humans + 1 robot ({episodes}, reading the 8-frame "
        f"history every step): RSS {memory['rss_start_mib']:.1f} -> "
        f"{memory['rss_end_mib']:.1f} MiB (growth {memory['rss_growth_mib']:+.2f} MiB), "
        f"{memory['steps_per_s']:,.0f} steps/s"
    )


def memory_only(args: argparse.Namespace, command: str) -> None:
    """``--memory-only``: the memory check alone, written to sim_memory.{json,md}."""
    json_path = output_folder(args.out) / "sim_memory.json"
    memory = memory_run(args.memory_steps, args.backend, args.memory_reset_every)
    print(f"memory: {memory_line(memory)}")
    atomic_write_json(
        json_path,
        {
            "benchmark": "benchmarks/sim_speed.py --memory-only",
            "command": command,
            "memory": memory,
            "machine": platform.platform(),
        },
    )
    text = f"# Crowd simulation memory\n\n`{command}`\n\n{memory_line(memory)}.\n"
    atomic_write_text(json_path.with_suffix(".md"), text)
    print(f"wrote {json_path} and {json_path.with_suffix('.md')}")


def main() -> None:
    args = build_parser().parse_args()
    command = command_line("benchmarks/sim_speed.py")
    if args.memory_only:
        memory_only(args, command)
        return
    json_path = output_folder(args.out) / "sim_speed.json"
    import_pysocialforce()  # fails here, not after the timing, when the bench extra is missing
    logging.disable(logging.INFO)  # PySocialForce logs every construction

    probe = make_ours(5, 0, args.backend, "default")
    probe.reset(np.random.default_rng(0))
    backend = probe._behavior.crowd.model.backend
    print(f"social-force backend: {backend}; step {STEP_S} s; {RUN_STEPS}-step runs, median\n")
    print(
        "| humans | ours, default (steps/s) | ours, coarse (steps/s) | PySocialForce (steps/s) "
        "| ratio default | ratio coarse |"
    )
    print("|---:|---:|---:|---:|---:|---:|")
    rows = speed_table(args.budget, args.backend)
    memory = memory_run(args.memory_steps, args.backend, args.memory_reset_every)
    print(f"\nmemory: {memory_line(memory)}")
    from importlib.metadata import version

    atomic_write_json(
        json_path,
        {
            "benchmark": "benchmarks/sim_speed.py",
            "command": command,
            "backend": backend,
            "step_s": STEP_S,
            "presets": PRESETS,
            "run_steps": RUN_STEPS,
            "sizes": rows,
            "memory": memory,
            "versions": {
                "python": platform.python_version(),
                "numpy": np.__version__,
                "pymunk": version("pymunk"),
                "pysocialforce": version("pysocialforce"),
                "numba": version("numba") if backend == "numba" else None,
            },
            "machine": platform.platform(),
        },
    )
    lines = [
        "# Crowd simulation speed",
        "",
        f"`{command}`; social-force backend {backend}; {STEP_S} s steps; "
        f"medians of alternating {RUN_STEPS}-step runs, garbage collector paused; numbers in "
        f"`{json_path.name}`. Circle crossing (CrowdNav's 4 m radius up to 20 people, larger "
        "beyond), no robot, pedestrians stop at their goals, same spawns for both simulators.",
        "",
        "- *default*: 0.1 s pymunk sub-steps, social force on each (the library default).",
        "- *coarse*: 0.2 s sub-steps, social force once per 0.4 s step as PySocialForce does",
        "  (faster; fast head-on pairs can overlap or pass through each other).",
        "",
        "| humans | ours, default (steps/s) | ours, coarse (steps/s) | PySocialForce (steps/s) "
        "| ratio default | ratio coarse | best-run ratio default / coarse |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    lines += [
        f"| {r['humans']} | {r['default_steps_per_s']:,.0f} | {r['coarse_steps_per_s']:,.0f} "
        f"| {r['pysocialforce_steps_per_s']:,.0f} | {r['default_ratio']:.1f}x "
        f"| {r['coarse_ratio']:.1f}x | {r['default_best_ratio']:.1f}x / "
        f"{r['coarse_best_ratio']:.1f}x |"
        for r in rows
    ]
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    lines += [
        "",
        f"`uptime` after the timing: `{load}`.",
        "",
        f"Memory (default preset): {memory_line(memory)}. `--memory-steps 1000000` runs the "
        "long check.",
        "",
        "Where a step goes at 5 and 20 humans (force evaluations, pymunk sub-steps, presence "
        "checks, ...): [sim_step_breakdown.md](sim_step_breakdown.md).",
    ]
    markdown_path = json_path.with_suffix(".md")
    atomic_write_text(markdown_path, "\n".join(lines) + "\n")
    print(f"wrote {json_path} and {markdown_path}")


if __name__ == "__main__":
    run_script(main)
