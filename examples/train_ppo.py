"""Train a PPO agent on CrowdGeo-v0 and save it as ``agents/<name>/{model.zip, card.json}``.

Run: ``python examples/train_ppo.py --steps 50000 --name ppo_circle_cv`` (minutes on a CPU). The
card records the env id, config, seed, command, versions and the evaluation metrics.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import crowdnav_geo  # noqa: F401
from crowdnav_geo.policies.training import train_ppo

AGENTS = Path(__file__).resolve().parents[1] / "agents"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="CrowdGeo-v0")
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--humans", type=int, default=5)
    parser.add_argument("--forecaster", default="constant_velocity")
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--name", default="ppo_circle_cv")
    parser.add_argument("--n-envs", type=int, default=1, help="sub-envs (forecasts batched)")
    parser.add_argument("--extractor", default=None, help="None or attention")
    parser.add_argument(
        "--reward", default="{}", help='reward weights as JSON, e.g. {"collision": 5}'
    )
    args = parser.parse_args()
    config = {"num_humans": args.humans, "forecast": {"name": args.forecaster}}
    if json.loads(args.reward):
        config["reward"] = json.loads(args.reward)
    card = train_ppo(
        AGENTS / args.name,
        env_id=args.env,
        config=config,
        total_timesteps=args.steps,
        seed=args.seed,
        eval_episodes=args.eval_episodes,
        command="python " + " ".join(["examples/train_ppo.py", *sys.argv[1:]]),
        n_envs=args.n_envs,
        extractor=args.extractor,
    )
    print(json.dumps(card["eval"], indent=2))


if __name__ == "__main__":
    main()
