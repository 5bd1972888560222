from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv

CONFIG = {"num_humans": 6, "forecast": {"name": "constant_velocity"}, "time_limit": 8.0}


def make_env():
    from crowdnav_geo.envs import parallel_env

    return parallel_env(num_robots=3, config=CONFIG)


def test_parallel_api():
    parallel_api_test(make_env(), num_cycles=40)


def test_parallel_seed():
    parallel_seed_test(make_env, num_cycles=40)


def test_spaces_are_cached_per_agent():
    env = make_env()
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2"]
    assert env.observation_space("robot_1") is env.observation_space("robot_1")
    assert env.action_space("robot_0") is env.action_space("robot_0")
    obs, _ = env.reset(seed=0)
    assert obs["robot_0"]["robots"].shape == (2 * 5,)
    # robot_1's view of robot_0 is the negated offset of robot_0's view of robot_1
    np.testing.assert_allclose(obs["robot_0"]["robots"][0:2], -obs["robot_1"]["robots"][0:2])


def test_robots_that_touch_both_collide():
    env = CrowdGeoParallelEnv(num_robots=2, config={**CONFIG, "num_humans": 0})
    obs, _ = env.reset(seed=0)
    ended = {}
    for _ in range(30):
        actions = {}
        for agent in env.agents:
            goal = obs[agent]["robot"][0:2]
            actions[agent] = goal / max(np.linalg.norm(goal), 1e-6)
        obs, _, terminations, _, infos = env.step(actions)
        ended.update({a: infos[a] for a in terminations if terminations[a]})
        if not env.agents:
            break
    # two robots on a circle heading for each other's start meet in the middle
    assert set(ended) == {"robot_0", "robot_1"}
    assert all(info["collision"] for info in ended.values())
    with pytest.raises(Exception, match="reset"):
        env.step({})
