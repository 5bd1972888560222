"""``crowdgeo env``: list the registered environments and evaluate planners on them."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Attach ``crowdgeo env list`` and ``crowdgeo env eval``."""
    parser = subparsers.add_parser("env", help="list CrowdGeo environments, evaluate planners")
    commands = parser.add_subparsers(dest="env_command", metavar="SUBCOMMAND", required=True)
    listing = commands.add_parser("list", help="registered ids with their scenario and defaults")
    listing.set_defaults(func=run_list)
    evaluate = commands.add_parser(
        "eval",
        help="CrowdNav-style metrics of a planner with each forecaster in the loop",
        description="Run a planner for --episodes episodes per forecaster and print the metrics "
        "table. With --config FILE the environment is the one the file's preset names "
        "(envs/doorway.toml runs CrowdGeo-Doorway-v0); the file's other keys override its config.",
    )
    evaluate.add_argument(
        "--env",
        default=None,
        help="environment id (default: the id of --config's preset, else CrowdGeo-v0)",
    )
    evaluate.add_argument("--config", default=None, help="scenario TOML file (see envs/)")
    evaluate.add_argument("--planner", default="predictive", help="planner name")
    evaluate.add_argument(
        "--forecasters",
        default="gnn,constant_velocity,oracle,none",
        help="comma-separated forecasters, one table row each",
    )
    evaluate.add_argument("--episodes", type=int, default=20, help="episodes per row")
    evaluate.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    evaluate.add_argument(
        "--gif", default=None, help="save the first episode as this GIF (default: no GIF)"
    )
    evaluate.set_defaults(func=run_eval)


def env_id_for_preset(preset: str) -> str | None:
    """The registered id whose preset is ``preset`` (``doorway`` -> ``CrowdGeo-Doorway-v0``).

    Returns:
        The id, or None for a preset that no id registers (it runs on ``CrowdGeo-v0``).
    """
    from crowdnav_geo.registration import ENV_SPECS

    for env_id, (_, kwargs) in ENV_SPECS.items():
        if kwargs.get("preset", "circle_crossing") == preset:
            return env_id
    return None


def resolve_env(env: str | None, config_file: str | None) -> tuple[str, dict[str, Any]]:
    """The env id and config overrides of ``crowdgeo env eval --env ENV --config FILE``.

    A file's ``preset`` picks the id (``--env``, if given, must be an id with that preset; a preset
    without an id of its own runs on ``CrowdGeo-v0``) and the overrides are the file's complete
    config. A file without ``preset`` overrides ``--env`` (default ``CrowdGeo-v0``).

    Raises:
        ConfigError: ``--env`` is not registered, runs another preset than the file names, or the
            file is not a valid scenario.
    """
    import gymnasium as gym

    import crowdnav_geo  # noqa: F401  (registers the ids)
    from crowdnav_geo.envs.config import env_config_from_file, env_overrides, load_env_config
    from crowdnav_geo.errors import ConfigError
    from crowdnav_geo.registration import ENV_SPECS

    if env is not None and env not in gym.registry:
        known = ", ".join(sorted(ENV_SPECS))
        raise ConfigError(f"--env {env!r} is not a registered id; CrowdGeo ids: {known}")
    if config_file is None:
        return env or "CrowdGeo-v0", {}
    overrides = load_env_config(config_file)
    if "preset" not in overrides:
        return env or "CrowdGeo-v0", overrides
    preset = str(overrides["preset"])
    config = env_config_from_file(config_file)  # checks the preset and every key
    own_id = env_id_for_preset(preset)
    if env is not None:
        env_preset = gym.spec(env).kwargs.get("preset", "circle_crossing")
        if env_preset != preset:
            raise ConfigError(
                f"--env {env} runs preset {env_preset!r} but {config_file} names preset "
                f"{preset!r}; drop --env or pick a file for {env}"
            )
    return env or own_id or "CrowdGeo-v0", env_overrides(config)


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
    from crowdnav_geo.envs.config import make_env_config
    from crowdnav_geo.envs.metrics import TABLE_LEGEND, metrics_table
    from crowdnav_geo.errors import ConfigError
    from crowdnav_geo.policies.evaluation import compare_forecasters

    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    env_id, config = resolve_env(args.env, args.config)
    if args.gif:  # fail before the episodes, not after them
        Path(args.gif).resolve().parent.mkdir(parents=True, exist_ok=True)
    import gymnasium as gym

    scenario = make_env_config(gym.spec(env_id).kwargs.get("preset", "circle_crossing"), config)
    rows = compare_forecasters(
        env_id,
        [n.strip() for n in args.forecasters.split(",") if n.strip()],
        args.planner,
        episodes=args.episodes,
        seed=args.seed,
        config=config,
        gif=args.gif,
    )
    source = f", config {args.config}" if args.config else ""
    print(
        f"{env_id} (scenario {scenario.scenario}{source}): {args.episodes} episode(s) per row, "
        f"seeds from {args.seed}"
    )
    print(metrics_table(rows))
    print(TABLE_LEGEND)
    return 0
