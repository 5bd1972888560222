"""Train one PPO policy shared by every robot of the PettingZoo env, then print the team table.

The parallel env (``flat_observation=True``: one Box per robot) goes through SuperSuit;
:class:`KeepDoneRobots` keeps a robot that reached its goal or collided in the batch with a zero
observation (its actions are ignored) until the whole team is done, ``pettingzoo_env_to_vec_env_v1``
turns the robots into vector-env slots, and ``concat_vec_envs_v1`` stacks ``--n-envs`` copies for
Stable-Baselines3. Every robot's experience trains the same weights (parameter sharing).

Run: ``python examples/train_multi_robot.py --robots 3 --timesteps 50000`` (minutes on a CPU).
The table: per-robot success/collision/timeout rates over all robots of all test episodes (95 %
Wilson intervals), and the team rates (every robot of an episode reached its goal / at least
one collided).
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs.metrics import aggregate_episodes, json_ready, wilson_interval
from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv
from crowdnav_geo.policies.evaluation import interval_table, with_intervals
from crowdnav_geo.scripting import script_parser


class KeepDoneRobots(BaseParallelWrapper):
    """Keeps every robot in the batch until the whole team is done ("black death").

    A robot that reached its goal or collided leaves the parallel env; here it stays, with a zero
    observation and zero reward, its actions ignored, until no robot is left, when every robot
    reports done at once (what SuperSuit's vector conversion needs). SuperSuit's own
    ``black_death_v3`` ends the episode only when every robot is both terminated and truncated
    on the same step, so a team whose last robot reaches its goal would step an empty env.
    """

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Reset; every robot is in ``agents``."""
        observations, infos = self.env.reset(seed=seed, options=options)
        self.agents = self.env.possible_agents[:]
        return self._fill(observations), infos

    def step(self, actions: dict[str, Any]) -> Any:
        """Step the live robots; pad the done ones; all done once the env has no robot left."""
        live = {agent: actions[agent] for agent in self.env.agents if agent in actions}
        observations, rewards, _, truncations, infos = self.env.step(live)
        done = not self.env.agents
        timeout = any(truncations.values())
        rewards = {agent: float(rewards.get(agent, 0.0)) for agent in self.agents}
        infos = {agent: infos.get(agent, {}) for agent in self.agents}
        terms = {agent: done and not timeout for agent in self.agents}
        truncs = {agent: done and timeout for agent in self.agents}
        observations = self._fill(observations)
        if done:
            self.agents = []
        return observations, rewards, terms, truncs, infos

    def _fill(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {
            agent: observations.get(agent, np.zeros_like(self.observation_space(agent).low))
            for agent in self.possible_agents
        }


def make_vec_env(robots: int, config: dict[str, Any], n_envs: int, seed: int) -> Any:
    """SB3 vector env over ``n_envs`` copies of the parallel env, robots as slots."""
    import supersuit as ss

    env = KeepDoneRobots(CrowdGeoParallelEnv(robots, config=config, flat_observation=True))
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = ss.concat_vec_envs_v1(vec, n_envs, num_cpus=0, base_class="stable_baselines3")
    seedable = seeded_vec_env(vec.venv)  # SuperSuit's wrapper cannot seed; SB3 calls seed()
    seedable.seed(seed)
    return seedable


def _seeded_wrapper() -> type:
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class Seeded(SB3VecEnvWrapper):
        """SuperSuit's SB3 wrapper whose ``seed`` seeds (by resetting) the concatenated envs."""

        def seed(self, seed: int | None = None) -> list[int | None]:
            self.venv.reset(seed=seed)
            return [seed] * self.num_envs

    return Seeded


def seeded_vec_env(venv: Any) -> Any:
    """Wrap SuperSuit's concatenated vector env for SB3 with a working ``seed``."""
    return _seeded_wrapper()(venv)


def team_table(
    model: Any, robots: int, config: dict[str, Any], episodes: int, seed: int
) -> dict[str, Any]:
    """Run the shared policy on ``episodes`` episodes; per-robot and team metrics."""
    env = CrowdGeoParallelEnv(robots, config=config, flat_observation=True)
    per_robot: list[dict[str, Any]] = []
    team_success = team_collision = 0
    for episode in range(episodes):
        observations, _ = env.reset(seed=seed + episode)
        summaries: dict[str, dict[str, Any]] = {}
        while env.agents:
            actions = {
                agent: model.predict(observations[agent], deterministic=True)[0]
                for agent in env.agents
            }
            observations, _, _, _, infos = env.step(actions)
            for agent, info in infos.items():
                if "episode_metrics" in info:
                    summaries[agent] = info["episode_metrics"]
        per_robot.extend(summaries.values())
        team_success += all(s["success"] for s in summaries.values())
        team_collision += any(s["collision"] for s in summaries.values())
    env.close()
    metrics = with_intervals(aggregate_episodes(per_robot))
    return {
        "robots": json_ready(metrics),
        "team_success": team_success / episodes,
        "team_success_ci": list(wilson_interval(team_success, episodes)),
        "team_collision": team_collision / episodes,
        "team_collision_ci": list(wilson_interval(team_collision, episodes)),
        "episodes": episodes,
        "first_seed": seed,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Train, evaluate and print; returns the result dict."""
    import torch
    from stable_baselines3 import PPO

    parser = script_parser(__doc__)
    parser.add_argument("--robots", type=int, default=3, help="robots sharing the policy")
    parser.add_argument("--humans", type=int, default=5, help="simulated humans")
    parser.add_argument("--forecaster", default="constant_velocity", help="forecaster in the loop")
    parser.add_argument("--timesteps", type=int, default=50_000, help="robot-steps in total")
    parser.add_argument("--n-envs", type=int, default=2, help="copies of the parallel env")
    parser.add_argument("--n-steps", type=int, default=512, help="PPO rollout per slot")
    parser.add_argument("--seed", type=int, default=0, help="seed of PPO and the envs")
    parser.add_argument("--eval-episodes", type=int, default=50, help="test episodes")
    parser.add_argument("--save", default=None, help="write the model zip here")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    config = {"num_humans": args.humans, "forecast": {"name": args.forecaster}}
    vec = make_vec_env(args.robots, config, args.n_envs, args.seed)
    batch = min(256, args.n_steps * vec.num_envs)
    model = PPO(
        "MlpPolicy",
        vec,
        n_steps=args.n_steps,
        batch_size=batch,
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    seconds = time.perf_counter() - start
    vec.close()
    if args.save:
        model.save(args.save)
    result = team_table(model, args.robots, config, args.eval_episodes, 10_000 + args.seed)
    result["train_seconds"] = seconds
    result["timesteps"] = int(model.num_timesteps)
    print(
        f"{args.robots} robots, {args.humans} humans, forecaster {args.forecaster}: "
        f"{result['timesteps']} robot-steps in {seconds:.0f} s; {args.eval_episodes} test "
        f"episodes from seed {result['first_seed']}"
    )
    print(interval_table({"per robot": result["robots"]}))
    lo, hi = result["team_success_ci"]
    clo, chi = result["team_collision_ci"]
    print(
        f"team: every robot succeeded {result['team_success']:.3f} [{lo:.3f}, {hi:.3f}]; "
        f"some robot collided {result['team_collision']:.3f} [{clo:.3f}, {chi:.3f}]"
    )
    print(json.dumps({k: v for k, v in result.items() if k != "robots"}))
    return result


if __name__ == "__main__":
    main()
