"""``crowdgeo demo``: a robot with the shipped GNN forecaster in the loop, crossing a crowd.

Runs a few episodes of ``CrowdGeo-v0`` with the prediction-aware sampling planner, prints the
CrowdNav-style metrics table (forecast ADE/FDE included) and writes a GIF of the first episode.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

DEFAULT_GIF = "crowdgeo_demo.gif"


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Attach ``crowdgeo demo``."""
    from crowdnav_geo.scripting import plain_text

    parser = subparsers.add_parser(
        "demo",
        help="run CrowdGeo-v0 episodes with a prediction-aware planner; print metrics, save a GIF",
        description=plain_text(__doc__),
    )
    parser.add_argument(
        "--env", default=None, help="environment id (default: CrowdGeo-v0, or the agent's)"
    )
    parser.add_argument(
        "--agent", default=None, help="run a trained agent (name under agents/, or its folder)"
    )
    parser.add_argument("--episodes", type=int, default=3, help="episodes per forecaster")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument(
        "--forecasters",
        default="gnn",
        help="comma-separated forecasters to compare, e.g. gnn,constant_velocity,oracle,none",
    )
    parser.add_argument(
        "--planner", default="predictive", help="planner name, e.g. predictive, goal"
    )
    parser.add_argument(
        "--humans", type=int, default=None, help="number of humans (default: the env's own)"
    )
    parser.add_argument("--gif", default=DEFAULT_GIF, help="GIF of the first episode")
    parser.add_argument("--no-gif", action="store_true", help="do not render or write a GIF")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the demo and print the table."""
    import crowdnav_geo  # noqa: F401  (registers the ids)
    from crowdnav_geo.envs.metrics import TABLE_LEGEND, metrics_table
    from crowdnav_geo.errors import ConfigError
    from crowdnav_geo.policies.evaluation import compare_forecasters

    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    config = {} if args.humans is None else {"num_humans": args.humans}
    gif = None if args.no_gif else args.gif
    if gif:  # fail before the episodes, not after them
        Path(gif).resolve().parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if args.agent is not None:
        from crowdnav_geo.policies.evaluation import agent_demo

        env_id, rows = agent_demo(args.agent, args.env, args.episodes, args.seed, config, gif)
        print(f"{env_id}: {args.episodes} episode(s), seeds from {args.seed}")
        print(metrics_table(rows))
        print(TABLE_LEGEND)
        if gif:
            print(f"wrote {gif}")
        return 0
    args.env = args.env or "CrowdGeo-v0"
    rows = compare_forecasters(
        args.env,
        [n.strip() for n in args.forecasters.split(",") if n.strip()],
        args.planner,
        episodes=args.episodes,
        seed=args.seed,
        config=config,
        gif=gif,
    )
    print(f"{args.env}: {args.episodes} episode(s) per forecaster, seeds from {args.seed}")
    print(metrics_table(rows))
    print(TABLE_LEGEND)
    if gif:
        print(f"wrote {gif}")
    print(f"({time.perf_counter() - start:.1f} s)")
    return 0
