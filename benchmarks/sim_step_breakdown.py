"""Where a simulation step goes at small crowds: per-step and per-sub-step costs, in CPU time.

``CrowdSimulation`` circle crossing (social force, 1 robot standing), default physics: one 0.4 s
step = 4 pymunk sub-steps of 0.1 s with the social force evaluated on each. The step is timed
whole, with the compiled sub-steps (``crowdnav_geo.sim.substeps_numba``) and with the Python
sub-step loop they replace, then again with its parts wrapped so that each call adds its time to
a bucket: the behaviour's per-step ``update``, the compiled runs of sub-steps
(``World.run_substeps``: force kernel, pymunk step, batched reads and writes), the Python loop's
force evaluations (``write_forces``) and pymunk sub-steps (``World.advance``), which only run where
the compiled path cannot, the presence checks, the command check and the history frames. "The
rest" is the step's own loops and bookkeeping plus the wrappers' cost.
Times are process CPU time (``time.process_time``), so that other load on the machine inflates
them less than wall time.

Run: ``python benchmarks/sim_step_breakdown.py --out docs/results`` (writes
``sim_step_breakdown.{md,json}``).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
from _machine import uptime_load

import crowdnav_geo.crowd.simulation as simulation_module
from crowdnav_geo.crowd import CrowdSimulation
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


def timed_parts(sim: CrowdSimulation, names: dict[str, tuple[Any, str]]) -> dict[str, float]:
    """Wrap the named methods of live objects so that each call adds its CPU time to a bucket."""
    buckets = dict.fromkeys(names, 0.0)
    clock = time.process_time
    for key, (owner, attribute) in names.items():
        method = getattr(owner, attribute)

        def wrapper(*args: Any, _method: Any = method, _key: str = key, **kwargs: Any) -> Any:
            start = clock()
            try:
                return _method(*args, **kwargs)
            finally:
                buckets[_key] += clock() - start

        setattr(owner, attribute, wrapper)
    return buckets


def step_time(humans: int, steps: int, compiled: bool) -> float:
    """CPU seconds per step, with the compiled sub-steps or the Python sub-step loop."""
    load = simulation_module.load_substeps_kernel
    if not compiled:
        simulation_module.load_substeps_kernel = lambda: None  # type: ignore[assignment]
    try:
        sim = CrowdSimulation({"num_humans": humans})
        sim.reset(np.random.default_rng(0))
        command = np.zeros((1, 2))
        for _ in range(50):
            sim.step(command)
        start = time.process_time()
        for _ in range(steps):
            sim.step(command)
        return (time.process_time() - start) / steps
    finally:
        simulation_module.load_substeps_kernel = load


def breakdown(humans: int, steps: int) -> dict[str, float]:
    """CPU microseconds per step of a step and its parts at ``humans`` pedestrians."""
    python_loop = min(step_time(humans, steps // 2, compiled=False) for _ in range(2))
    bare = min(step_time(humans, steps // 2, compiled=True) for _ in range(2))
    sim = CrowdSimulation({"num_humans": humans})
    sim.reset(np.random.default_rng(0))
    command = np.zeros((1, 2))
    for _ in range(50):
        sim.step(command)
    clock = time.process_time
    world, behavior = sim._world, sim._behavior
    buckets = timed_parts(
        sim,
        {
            "behaviour update (per step)": (behavior, "update"),
            "compiled sub-steps (forces, pymunk, batch I/O)": (world, "run_substeps"),
            "Python-loop force evaluations": (behavior, "write_forces"),
            "Python-loop pymunk sub-steps + batch I/O": (world, "advance"),
            "presence checks": (sim, "_update_presence"),
            "command check": (sim, "_check_command"),
            "history frames": (sim, "_record_frames"),
        },
    )
    start = clock()
    for _ in range(steps):
        sim.step(command)
    whole = (clock() - start) / steps
    parts = {
        "whole step, Python sub-step loop (unwrapped)": 1e6 * python_loop,
        "whole step (unwrapped)": 1e6 * bare,
        "whole step (parts wrapped)": 1e6 * whole,
    }
    parts.update({key: 1e6 * seconds / steps for key, seconds in buckets.items()})
    parts["the rest: loops, bookkeeping, wrappers"] = 1e6 * (whole - sum(buckets.values()) / steps)
    parts["sub-steps per step"] = float(sim.config.physics_substeps)
    parts["force evaluations per step"] = float(sim.config.force_updates)
    return parts


OPTIONS = """\
Options at small crowds, as measured (process CPU time, 1,000-step runs):

- Presence checks: goal-seeking crowds (social force, ORCA) change presence only in the
  behaviour's per-step ``update``, so the simulation now checks it once per step (after the
  first sub-step, as before) instead of after every sub-step; trajectories, presence and contacts
  are bit-identical (hash over 3 x 400 steps at 5 and 20 humans, both behaviours). Replayed crowds
  still check every sub-step (their tracks appear and vanish with time).
- Fewer force evaluations (``force_updates`` 2 or 1 instead of 4): 62 -> 57 / 59 us per step at
  5 humans, 152 -> 147 / 125 us at 20: under 10 % at 5 humans, because the force kernel is not
  where a small crowd's step goes; crowd_realism measured more contacts and jitter at 0.2 s, so
  the default stays at one evaluation per sub-step.
- Compiled sub-steps (``crowdnav_geo.sim.substeps_numba``): for social-force crowds the
  force kernel, the batched write, pymunk's step and the batched read of consecutive sub-steps
  run in one numba call, which calls pymunk's C functions (``cpSpaceStep``, ``cpSpaceEachBody``
  with pymunk's batch iterators) through their addresses; it stops for Python where presence may
  change (after the first sub-step, only if the step's ``update`` changed somebody's presence),
  where a history frame falls due and where a body is faster than the world allows. States,
  contacts and history are bit-identical to the Python loop (``tests/sim/test_substeps_numba.py``;
  hashes of whole episodes of every env id). The table's first two rows give the step with the
  Python loop and with the compiled runs, timed in the same run. Corridor and doorway crowds
  (steering targets computed in Python), ORCA and replayed crowds keep the Python loop.
"""


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--humans", type=int, nargs="+", default=[5, 20], help="crowd sizes")
    parser.add_argument("--steps", type=int, default=5000, help="timed steps per crowd size")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out) / "sim_step_breakdown.json"
    command = command_line("benchmarks/sim_step_breakdown.py")
    results = {str(h): breakdown(h, args.steps) for h in args.humans}
    load = uptime_load()
    keys = list(next(iter(results.values())))
    header = "| part [us CPU per step] | " + " | ".join(f"{h} humans" for h in results) + " |"
    lines = [header, "|---|" + "---:|" * len(results)]
    for key in keys:
        lines.append(f"| {key} | " + " | ".join(f"{r[key]:.1f}" for r in results.values()) + " |")
    table = "\n".join(lines)
    print(table)
    atomic_write_text(
        out.with_suffix(".md"),
        "# Where a simulation step goes\n\n"
        f"`{command}`: social-force circle crossing, 1 robot standing, default physics (4 "
        "sub-steps of 0.1 s, the force evaluated on each); process CPU time over "
        f"{args.steps} steps, each part summed over its calls during real steps; load average "
        f"(1, 5, 15 min) at the end: {load}.\n\n"
        f"{table}\n\n{OPTIONS}\n",
    )
    atomic_write_json(out, {"command": command, "uptime": load, "results_us": results})
    print(f"wrote {out} and {out.with_suffix('.md')}")


if __name__ == "__main__":
    run_script(main)
