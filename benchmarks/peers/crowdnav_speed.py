"""CrowdNav's CrowdSim beside CrowdGeo, no predictor, side by side in one run.

Cases, each at 5 and 20 humans, random holonomic actions, ``step()`` timed alone (resets apart):

- CrowdNav ``CrowdSim`` (its ``env.config``: 0.25 s step, ORCA humans through Python-RVO2, robot
  invisible, circle of radius 4 m, kinematic agents, no contact physics);
- ``CrowdGeo-v0`` (0.4 s step, social-force humans, pymunk contacts in 0.1 s sub-steps);
- ``CrowdGeo-CrowdNav-v0`` (CrowdNav's protocol: 0.25 s step, ORCA humans through pyrvo, robot
  invisible, circle of radius 4 m, with pymunk contacts).

Both are reported per step and per simulated second (steps/s times the step length). Needs the
CrowdNav checkout (``CROWDNAV_ROOT`` or ``--peers``), ``gym`` 0.15 and Python-RVO2 importable as
``rvo2``; see ``benchmarks/peers/README.md``. Run:
``python benchmarks/peers/crowdnav_speed.py --out docs/results``.
"""

from __future__ import annotations

import configparser
import logging
import platform
from pathlib import Path
from typing import Any

import numpy as np
from _peers import (
    DEFAULT_PEERS,
    add_to_path,
    alternate,
    load_line,
    markdown_table,
    median,
    paired_summary,
    peer_root,
    timed_steps,
    write_results,
)

from crowdnav_geo.envs import CrowdGeoEnv
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

#: This script, as the results quote it.
SCRIPT = "benchmarks/peers/crowdnav_speed.py"


def crowdnav_case(root: Path, humans: int, seed: int) -> tuple[Any, float]:
    """(a timed-steps case, the step length [s]) of CrowdNav's CrowdSim with ``humans`` humans."""
    add_to_path(root)
    from crowd_sim.envs.crowd_sim import CrowdSim
    from crowd_sim.envs.policy.orca import ORCA
    from crowd_sim.envs.utils.action import ActionXY
    from crowd_sim.envs.utils.robot import Robot

    logging.disable(logging.INFO)
    config = configparser.RawConfigParser()
    config.read(root / "crowd_nav" / "configs" / "env.config")
    config.set("sim", "human_num", str(humans))
    env = CrowdSim()
    env.configure(config)
    robot = Robot(config, "robot")
    robot.set_policy(ORCA())  # only consulted at reset; the actions below are ours
    env.set_robot(robot)
    rng = np.random.default_rng(seed)
    actions = [ActionXY(*v) for v in rng.uniform(-1.0, 1.0, (1000, 2))]
    env.reset(phase="test")
    count = [0]

    def step() -> bool:
        count[0] += 1
        _, _, done, _ = env.step(actions[count[0] % 1000])
        return bool(done)

    return timed_steps(step, lambda: env.reset(phase="test")), env.time_step


def crowdgeo_case(env_id: str, humans: int, seed: int) -> tuple[Any, float]:
    """(a timed-steps case, the step length [s]) of one of our ids, no forecaster."""
    import gymnasium as gym

    config = {"num_humans": humans, "forecast": {"name": "none"}}
    if env_id == "CrowdGeo-CrowdNav-v0":
        config["observation"] = {"max_humans": humans}
    env: CrowdGeoEnv = gym.make(env_id, config=config).unwrapped  # type: ignore[assignment]
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (1000, 2)).astype(np.float32)
    count = [0]

    def step() -> bool:
        count[0] += 1
        _, _, terminated, truncated, _ = env.step(actions[count[0] % 1000])
        return bool(terminated or truncated)

    return timed_steps(step, lambda: env.reset()), env.config.dt


def build_parser() -> Any:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--peers", type=Path, default=DEFAULT_PEERS, help="folder of checkouts")
    parser.add_argument("--steps", type=int, default=2000, help="timed steps per repetition")
    parser.add_argument("--repeats", type=int, default=5, help="alternating repetitions")
    parser.add_argument("--humans", type=int, nargs="+", default=[5, 20], help="crowd sizes")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out)
    root = peer_root("crowdnav", args.peers)
    rows, data = [], {"benchmark": "peers_crowdnav", "command": command_line(SCRIPT), "rows": []}
    for humans in args.humans:
        built = {
            "CrowdNav CrowdSim": crowdnav_case(root, humans, 0),
            "CrowdGeo-v0": crowdgeo_case("CrowdGeo-v0", humans, 0),
            "CrowdGeo-CrowdNav-v0": crowdgeo_case("CrowdGeo-CrowdNav-v0", humans, 0),
        }
        for case, _ in built.values():  # warm-up (numba, caches)
            case(50)
        rates = alternate({k: v[0] for k, v in built.items()}, args.steps, args.repeats)
        load = load_line()
        peer = median(rates["CrowdNav CrowdSim"])
        peer_dt = built["CrowdNav CrowdSim"][1]
        for name, (_, dt) in built.items():
            rate = median(rates[name])
            row = [
                str(humans),
                name,
                f"{dt:g}",
                f"{rate:,.0f}",
                f"{min(rates[name]):,.0f}-{max(rates[name]):,.0f}",
                f"{rate * dt:,.0f}",
                f"{rate / peer:.2f}x",
                paired_summary(rates[name], rates["CrowdNav CrowdSim"]),
                f"{rate * dt / (peer * peer_dt):.2f}x",
                load.split("load average:")[-1].strip(),
            ]
            rows.append(row)
            data["rows"].append(
                {"humans": humans, "case": name, "dt": dt, "steps_per_s": rates[name]}
            )
        print(markdown_table(HEADER, rows))
    preamble = (
        f"`{command_line(SCRIPT)}`; {args.repeats} alternating repetitions of {args.steps} "
        "steps per case (medians; the range over repetitions beside), random holonomic actions, "
        "`step()` timed alone. Ratios are against CrowdNav at the same crowd size: the ratio "
        "of the medians, and the median and range of the ratios within each repetition (the two "
        "are timed back to back, so drifts in the machine's speed cancel within a pair). "
        "Differences: CrowdNav steps 0.25 s with kinematic ORCA agents (Python-RVO2, one RVO "
        "simulator per human per step), no contact physics, and returns a list of agent states; "
        "CrowdGeo-v0 steps 0.4 s with social-force humans on pymunk (0.1 s sub-steps, contacts "
        "resolved) and builds the Dict observation, reward terms and running metrics every step; "
        "CrowdGeo-CrowdNav-v0 is CrowdNav's protocol (0.25 s, ORCA humans through pyrvo, robot "
        "invisible) on the same pymunk world. "
        f"Python {platform.python_version()}."
    )
    write_results(
        out,
        "peers_crowdnav",
        "CrowdNav beside CrowdGeo, no predictor",
        preamble,
        markdown_table(HEADER, rows),
        data,
    )


HEADER = [
    "humans",
    "env",
    "step [s]",
    "steps/s",
    "range",
    "sim s / s",
    "ratio per step",
    "per step, per-repetition ratios: median (range)",
    "ratio per sim s",
    "load (1, 5, 15 min)",
]


if __name__ == "__main__":
    run_script(main)
