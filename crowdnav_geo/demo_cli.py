"""``crowdgeo demo``: a robot with the shipped GNN forecaster in the loop, crossing a crowd.

Runs a few episodes of ``CrowdGeo-v0`` with the prediction-aware sampling planner, prints the
CrowdNav-style metrics table (forecast ADE/FDE included) and writes a GIF of the first episode.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

DEFAULT_GIF = "crowdgeo_demo.gif"


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Attach ``crowdgeo demo``."""
    parser = subparsers.add_parser(
        "demo",
        help="run CrowdGeo-v0 episodes with a prediction-aware planner; print metrics, save a GIF",
        description=__doc__,
    )
    parser.add_argument(
        "--env", default="CrowdGeo-v0", help="environment id (default: %(default)s)"
    )
    parser.add_argument("--episodes", type=int, default=3, help="episodes per forecaster (3)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (0)")
    parser.add_argument(
        "--forecasters",
        default="gnn",
        help="comma-separated forecasters to compare, e.g. gnn,constant_velocity,none (gnn)",
    )
    parser.add_argument("--planner", default="predictive", help="predictive or goal (predictive)")
    parser.add_argument("--humans", type=int, default=None, help="number of humans (env default)")
    parser.add_argument("--gif", default=DEFAULT_GIF, help="GIF of the first episode (%(default)s)")
    parser.add_argument("--no-gif", action="store_true", help="do not render or write a GIF")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the table."""
    import gymnasium as gym

    import crowdnav_geo  # noqa: F401  (registers the ids)
    from crowdnav_geo.envs.metrics import aggregate_episodes, metrics_table
    from crowdnav_geo.policies import make_planner, run_episode
    from crowdnav_geo.rendering import save_gif

    if args.episodes < 1:
        raise SystemExit("crowdgeo demo: --episodes must be >= 1")
    rows: dict[str, dict[str, float]] = {}
    gif_written = None
    start = time.perf_counter()
    for name in [n.strip() for n in args.forecasters.split(",") if n.strip()]:
        config: dict[str, Any] = {"forecast": {"name": name}}
        if args.humans is not None:
            config["num_humans"] = args.humans
        render = not args.no_gif and gif_written is None
        env = gym.make(args.env, config=config, render_mode="rgb_array" if render else None)
        planner = make_planner(args.planner)
        summaries = []
        for episode in range(args.episodes):
            frames: list[Any] | None = [] if render and episode == 0 else None
            summaries.append(run_episode(env, planner.act, seed=args.seed + episode, frames=frames))
            if frames:
                save_gif(args.gif, frames, fps=env.metadata.get("render_fps", 10))
                gif_written = args.gif
        env.close()
        rows[f"{args.planner} + {name}"] = aggregate_episodes(summaries)
    elapsed = time.perf_counter() - start
    print(f"{args.env}: {args.episodes} episode(s) per forecaster, seeds from {args.seed}")
    print(metrics_table(rows))
    if gif_written:
        print(f"wrote {gif_written}")
    print(f"({elapsed:.1f} s)")
    return 0
