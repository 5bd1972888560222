"""``crowdgeo env``: list the registered environments and evaluate planners on them."""

from __future__ import annotations

import argparse


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Attach ``crowdgeo env list`` and ``crowdgeo env eval``."""
    parser = subparsers.add_parser("env", help="list CrowdGeo environments, evaluate planners")
    commands = parser.add_subparsers(dest="env_command", metavar="SUBCOMMAND", required=True)
    listing = commands.add_parser("list", help="registered ids with their scenario and defaults")
    listing.set_defaults(func=run_list)
    evaluate = commands.add_parser(
        "eval", help="CrowdNav-style metrics of a planner with each forecaster in the loop"
    )
    evaluate.add_argument("--env", default="CrowdGeo-v0")
    evaluate.add_argument("--config", default=None, help="scenario TOML file (see envs/)")
    evaluate.add_argument("--planner", default="predictive")
    evaluate.add_argument("--forecasters", default="gnn,constant_velocity,oracle,none")
    evaluate.add_argument("--episodes", type=int, default=20)
    evaluate.add_argument("--seed", type=int, default=0)
    evaluate.add_argument("--gif", default=None, help="save the first episode as a GIF")
    evaluate.set_defaults(func=run_eval)


def run_list(args: argparse.Namespace) -> int:
    """Print every registered CrowdGeo id."""
    from crowdnav_geo.envs.config import make_env_config
    from crowdnav_geo.registration import ENV_SPECS

    print("| id | scenario | humans | dt [s] | time limit [s] | observation | forecaster |")
    print("|---|---|---|---|---|---|---|")
    for env_id, (_, kwargs) in ENV_SPECS.items():
        cfg = make_env_config(kwargs.get("preset", "circle_crossing"))
        humans = cfg.num_humans if not cfg.scenario.startswith("replay") else "recording"
        print(
            f"| {env_id} | {cfg.scenario} | {humans} | {cfg.dt} | {cfg.time_limit} | "
            f"{cfg.observation.type} | {cfg.forecast.name} |"
        )
    return 0


def run_eval(args: argparse.Namespace) -> int:
    """Evaluate and print the table."""
    import crowdnav_geo  # noqa: F401
    from crowdnav_geo.envs.config import load_env_config
    from crowdnav_geo.envs.metrics import metrics_table
    from crowdnav_geo.policies.evaluation import compare_forecasters

    config = {}
    if args.config:
        config = load_env_config(args.config)
        config.pop("preset", None)
    rows = compare_forecasters(
        args.env,
        [n.strip() for n in args.forecasters.split(",") if n.strip()],
        args.planner,
        episodes=args.episodes,
        seed=args.seed,
        config=config,
        gif=args.gif,
    )
    print(f"{args.env}: {args.episodes} episode(s) per row, seeds from {args.seed}")
    print(metrics_table(rows))
    return 0
