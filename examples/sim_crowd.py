"""Run a crowd scenario with a robot that drives straight at its goal, and plot the trajectories.

python examples/sim_crowd.py                                  # circle crossing, 10 people
python examples/sim_crowd.py --scenario doorway --humans 12
python examples/sim_crowd.py --scenario replay_zara1 --reactive --plot zara1.png
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from crowdnav_geo.crowd import CrowdSimulation, available_scenarios
from crowdnav_geo.io import atomic_path
from crowdnav_geo.scripting import run_script, script_parser


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__)
    parser.add_argument(
        "--scenario",
        default="circle_crossing",
        choices=available_scenarios(),
        help="crowd scenario",
    )
    parser.add_argument("--humans", type=int, default=10, help="simulated pedestrians")
    parser.add_argument("--steps", type=int, default=60, help="control steps of 0.4 s")
    parser.add_argument("--speed", type=float, default=1.0, help="robot speed [m/s]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the spawns")
    parser.add_argument("--reactive", action="store_true", help="replayed people avoid the robot")
    parser.add_argument("--invisible", action="store_true", help="people ignore the robot")
    parser.add_argument(
        "--plot", default=None, help="save a PNG of the trajectories here (default: no plot)"
    )
    return parser


def simulate(args: argparse.Namespace) -> tuple[CrowdSimulation, dict[str, Any]]:
    """Run the scenario; return the simulation and its tracks (humans, present, robot, hits)."""
    sim = CrowdSimulation(
        {
            "scenario": args.scenario,
            "num_humans": args.humans,
            "robot_visible": not args.invisible,
            "replay": {"reactive": args.reactive},
        }
    )
    sim.reset(np.random.default_rng(args.seed))
    humans, robots, present, collisions = [], [], [], []
    for _ in range(args.steps):
        offset = sim.robots.goals - sim.robots.positions
        distance = np.linalg.norm(offset, axis=1, keepdims=True)
        command = (
            offset / np.maximum(distance, 1e-9) * np.minimum(args.speed, distance / sim.config.dt)
        )
        collisions += sim.step(command)
        humans.append(sim.humans.positions.copy())
        present.append(sim.humans.present.copy())
        robots.append(sim.robots.positions.copy())
    tracks = {
        "humans": np.array(humans),  # [T, H, 2] m
        "present": np.array(present),  # bool [T, H]
        "robot": np.array(robots)[:, 0],  # [T, 2] m
        "collisions": collisions,
    }
    return sim, tracks


def plot_trajectories(sim: CrowdSimulation, tracks: dict[str, Any], title: str) -> Any:
    """A matplotlib figure of the walls, every pedestrian's track and the robot's, in metres."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6, 6))
    for (x0, y0), (x1, y1) in sim.walls:
        axis.plot([x0, x1], [y0, y1], color="black", linewidth=2)
    trail, seen = tracks["humans"], tracks["present"]
    for i in range(trail.shape[1]):  # absent frames (exits, replay gaps) break the line
        points = np.where(seen[:, i, None], trail[:, i], np.nan)
        axis.plot(points[:, 0], points[:, 1], linewidth=1)
    robot = tracks["robot"]
    axis.plot(robot[:, 0], robot[:, 1], color="red", linewidth=2.5, label="robot")
    goal = sim.robots.goals[0]
    axis.plot(*goal, marker="x", color="red", markersize=10, linestyle="none", label="goal")
    axis.plot([], [], color="gray", linewidth=1, label="pedestrians (one colour each)")
    if len(sim.walls):
        axis.plot([], [], color="black", linewidth=2, label="walls")
    axis.set_xlabel("x [m]")
    axis.set_ylabel("y [m]")
    axis.set_title(title)
    axis.set_aspect("equal")
    axis.legend(loc="best", fontsize="small")
    return figure


def main() -> None:
    args = build_parser().parse_args()
    sim, tracks = simulate(args)
    print(f"{args.scenario}: {len(sim.humans.present)} pedestrians, {sim.time:.1f} s simulated")
    print(f"robot at {sim.robots.positions[0].round(2)}, goal {sim.robots.goals[0].round(2)}")
    kinds: dict[str, int] = {}
    for collision in tracks["collisions"]:
        kinds[collision.kind] = kinds.get(collision.kind, 0) + 1
    print("collisions:", kinds or "none")
    if args.plot:
        title = f"{args.scenario}: {args.steps} steps of {sim.config.dt} s"
        figure = plot_trajectories(sim, tracks, title)
        with atomic_path(args.plot) as tmp:
            figure.savefig(tmp, dpi=100, format="png")
        print(f"saved {args.plot}")


if __name__ == "__main__":
    run_script(main)
