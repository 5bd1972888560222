"""``crowdgeo policy``: train SB3 agents, evaluate agents and planners on a protocol's test set."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from crowdnav_geo.errors import ConfigError


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Attach ``crowdgeo policy train``, ``evaluate``, ``list`` and ``sweep``."""
    parser = subparsers.add_parser(
        "policy", help="train SB3 agents; evaluate agents and planners (CrowdNav-style tables)"
    )
    commands = parser.add_subparsers(dest="policy_command", metavar="SUBCOMMAND", required=True)

    train = commands.add_parser(
        "train",
        help="train a PPO or SAC agent into agents/<name>/ (model.zip + card.json)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    train.add_argument("--algo", choices=("ppo", "sac"), default="ppo", help="algorithm")
    train.add_argument("--env", default="CrowdGeo-CrowdNav-v0", help="environment id")
    train.add_argument("--config", default=None, help="scenario TOML file of EnvConfig overrides")
    train.add_argument("--timesteps", type=int, default=200_000, help="environment steps")
    train.add_argument("--seed", type=int, default=0, help="seed of the algorithm and envs")
    train.add_argument("--forecaster", default=None, help="forecaster name (default: the env's)")
    train.add_argument("--n-envs", type=int, default=8, help="sub-envs, forecasts batched")
    train.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes to spread the sub-envs over (same rollouts; pays off with idle cores)",
    )
    train.add_argument(
        "--extractor", choices=("attention", "flatten"), default="attention", help="features"
    )
    train.add_argument("--name", default=None, help="agent name (default: <algo>_<env>_<seed>)")
    train.add_argument("--out", default=None, help="agent folder (default: agents/<name>)")
    train.add_argument("--eval-episodes", type=int, default=500, help="test episodes for the card")
    train.add_argument(
        "--checkpoint-every", type=int, default=50_000, help="env steps between checkpoints"
    )
    train.add_argument(
        "--algo-kwargs",
        default=None,
        help="JSON object of SB3 algorithm arguments, e.g. '{\"n_steps\": 256}' "
        '(its "policy_kwargs" merge with the extractor\'s)',
    )
    train.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="stop training after this much wall-clock time (resumes count what came before)",
    )
    train.add_argument("--no-tensorboard", action="store_true", help="do not log to <out>/tb")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    train.set_defaults(func=run_train)

    evaluate = commands.add_parser(
        "evaluate",
        help="CrowdNav-style table with 95 %% Wilson intervals on an env id's test set",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    who = evaluate.add_mutually_exclusive_group(required=True)
    who.add_argument("--agent", default=None, help="agent name under agents/, or its folder")
    who.add_argument("--planner", default=None, help="planner name (see: crowdgeo policy list)")
    evaluate.add_argument("--env", default="CrowdGeo-CrowdNav-v0", help="environment id")
    evaluate.add_argument("--config", default=None, help="scenario TOML file of overrides")
    evaluate.add_argument("--forecaster", default=None, help="forecaster (default: the env's)")
    evaluate.add_argument("--episodes", type=int, default=500, help="test episodes")
    evaluate.add_argument(
        "--seed", type=int, default=None, help="first seed (default: the id's test set, 10000)"
    )
    evaluate.add_argument("--json", action="store_true", help="print the result as JSON")
    evaluate.add_argument(
        "--out",
        type=Path,
        default=None,
        help="also write the result, with every episode's outcome, to this JSON file",
    )
    evaluate.add_argument("--no-progress", action="store_true", help="no progress bar")
    evaluate.set_defaults(func=run_evaluate)

    listing = commands.add_parser("list", help="registered planners and shipped agents")
    listing.set_defaults(func=run_list)

    from crowdnav_geo.scaleout.policy_sweep import add_sweep_parser

    add_sweep_parser(commands)  # crowdgeo policy sweep: a grid of train_agent runs as trials


def _config(path: str | None) -> dict[str, Any]:
    if path is None:
        return {}
    from crowdnav_geo.envs.config import load_env_config

    config = load_env_config(path)
    preset = config.pop("preset", None)
    if preset is not None:
        raise ConfigError(f"{path}: 'preset' is set by the env id here; remove it (got {preset!r})")
    return config


def _json_object(text: str | None, flag: str) -> dict[str, Any]:
    if text is None:
        return {}
    import json

    try:
        value = json.loads(text)
    except ValueError as error:
        raise ConfigError(f"{flag}: not valid JSON ({error})") from None
    if not isinstance(value, dict):
        raise ConfigError(f"{flag}: must be a JSON object, got {type(value).__name__}")
    return value


def run_train(args: argparse.Namespace) -> int:
    """Train and print the card's test table."""
    import crowdnav_geo  # noqa: F401  (registers the ids)
    from crowdnav_geo.policies.evaluation import interval_table
    from crowdnav_geo.policies.training import AGENTS_DIR, train_agent

    if args.timesteps < 1:
        raise ConfigError(f"--timesteps must be >= 1, got {args.timesteps}")
    if args.eval_episodes < 0:
        raise ConfigError(f"--eval-episodes must be >= 0, got {args.eval_episodes}")
    if args.max_minutes is not None and not args.max_minutes > 0:
        raise ConfigError(f"--max-minutes must be > 0, got {args.max_minutes}")
    config = _config(args.config)
    algo_kwargs = _json_object(args.algo_kwargs, "--algo-kwargs")
    name = args.name or f"{args.algo}_{args.env.lower().replace('-', '_')}_seed{args.seed}"
    out = Path(args.out) if args.out else AGENTS_DIR / name
    command = args.command_line
    card = train_agent(
        out,
        algo=args.algo,
        env_id=args.env,
        config=config,
        total_timesteps=args.timesteps,
        seed=args.seed,
        forecaster=args.forecaster,
        n_envs=args.n_envs,
        workers=args.workers,
        extractor=None if args.extractor == "flatten" else args.extractor,
        eval_episodes=args.eval_episodes,
        checkpoint_every=args.checkpoint_every,
        progress=not args.no_progress,
        tensorboard=not args.no_tensorboard,
        command=command,
        algo_kwargs=algo_kwargs,
        max_seconds=None if args.max_minutes is None else 60.0 * args.max_minutes,
    )
    print(f"wrote {out}/model.zip and card.json ({card['train_seconds']:.0f} s of training)")
    if card["eval"]:
        result = card["eval"]
        print(f"{args.env}: {result['episodes']} episodes from seed {result['first_seed']}")
        print(interval_table({out.name: result["metrics"]}))
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    """Evaluate and print the table (or JSON)."""
    import crowdnav_geo  # noqa: F401
    from crowdnav_geo.envs.metrics import json_ready
    from crowdnav_geo.io import atomic_write_json
    from crowdnav_geo.policies.evaluation import evaluate_policy, interval_table

    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    target = args.planner if args.planner is not None else args.agent
    if args.planner is not None:
        from crowdnav_geo.policies.planners import make_planner

        target = make_planner(args.planner)  # unknown name: a clean error before any episode
    result = evaluate_policy(
        target,
        args.env,
        episodes=args.episodes,
        seed=args.seed,
        config=_config(args.config),
        forecaster=args.forecaster,
        progress=not args.no_progress and not args.json,
    )
    result = {**result, "per_episode": [json_ready(e) for e in result["per_episode"]]}
    if args.out is not None:
        atomic_write_json(args.out, {**result, "command": args.command_line})
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    forecaster = result["config"].get("forecast", {}).get("name", "env default")
    print(
        f"{args.env}: {result['episodes']} episodes from seed {result['first_seed']}, "
        f"forecaster {forecaster}"
    )
    print(interval_table({result["policy"]: result["metrics"]}))
    return 0


def run_list(args: argparse.Namespace) -> int:
    """Print the planners and the agents under agents/."""
    from crowdnav_geo.policies.planners import available_planners
    from crowdnav_geo.policies.training import AGENTS_DIR

    print("planners: " + ", ".join(available_planners()))
    print("agents:")
    for card_path in sorted(AGENTS_DIR.glob("*/card.json")):
        card = json.loads(card_path.read_text(encoding="utf-8"))
        print(f"  {card_path.parent.name}: {card.get('algorithm')} on {card.get('env_id')}")
    return 0
