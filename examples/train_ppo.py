"""Train a PPO agent on CrowdGeo-v0 and save it as ``<out>/<name>/{model.zip, card.json}``.

Run: ``python examples/train_ppo.py --steps 50000 --name ppo_circle_cv`` (minutes on a CPU). The
card records the env id, config, seed, command (ready to paste into a shell), versions and the
evaluation metrics. ``--out agents`` puts the agent beside the shipped ones.
"""

from __future__ import annotations

import argparse
import json

import crowdnav_geo  # noqa: F401
from crowdnav_geo.errors import ConfigError
from crowdnav_geo.policies.training import train_ppo
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--env", default="CrowdGeo-v0", help="environment id")
    parser.add_argument("--steps", type=int, default=50_000, help="PPO environment steps")
    parser.add_argument("--seed", type=int, default=0, help="seed of PPO and the env")
    parser.add_argument("--humans", type=int, default=5, help="humans in the crowd")
    parser.add_argument("--forecaster", default="constant_velocity", help="forecaster in the loop")
    parser.add_argument(
        "--eval-episodes", type=int, default=200, help="evaluation episodes for the card"
    )
    parser.add_argument("--name", default="ppo_circle_cv", help="agent folder name under --out")
    parser.add_argument("--n-envs", type=int, default=1, help="sub-envs (forecasts batched)")
    parser.add_argument(
        "--extractor", default=None, help="features extractor: attention (default: SB3's own)"
    )
    parser.add_argument(
        "--reward", default="{}", help='reward weights as JSON, e.g. {"collision": 5}'
    )
    return parser


def main() -> None:
    args = build_parser().parse_args()
    try:
        reward = json.loads(args.reward)
    except json.JSONDecodeError as error:
        raise ConfigError(f"--reward: not valid JSON ({error}): {args.reward!r}") from error
    config = {"num_humans": args.humans, "forecast": {"name": args.forecaster}}
    if reward:
        config["reward"] = reward
    card = train_ppo(
        output_folder(args.out) / args.name,
        env_id=args.env,
        config=config,
        total_timesteps=args.steps,
        seed=args.seed,
        eval_episodes=args.eval_episodes,
        command=command_line("examples/train_ppo.py"),
        n_envs=args.n_envs,
        extractor=args.extractor,
    )
    print(json.dumps(card["eval"], indent=2))


if __name__ == "__main__":
    run_script(main)
