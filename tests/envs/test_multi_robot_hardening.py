"""The parallel env's flat observation, unambiguous episode ends and reset options."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo.test import parallel_api_test

from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv
from crowdnav_geo.envs.wrappers import DictFlattener

CONFIG = {"num_humans": 4, "forecast": {"name": "constant_velocity"}, "time_limit": 4.0}


def test_flat_observation_is_one_box_matching_the_dict():
    flat = CrowdGeoParallelEnv(2, config=CONFIG, flat_observation=True)
    plain = CrowdGeoParallelEnv(2, config=CONFIG)
    space = flat.observation_space("robot_0")
    assert isinstance(space, spaces.Box) and space.dtype == np.float32
    flatten = DictFlattener(plain.observation_space("robot_0"))
    assert space == flatten.space
    obs_flat, _ = flat.reset(seed=3)
    obs_plain, _ = plain.reset(seed=3)
    for _ in range(3):
        for agent in obs_flat:
            assert space.contains(obs_flat[agent])
            np.testing.assert_array_equal(obs_flat[agent], flatten(obs_plain[agent]))
        actions = {agent: np.array([0.3, 0.8]) for agent in flat.agents}
        obs_flat = flat.step(actions)[0]
        obs_plain = plain.step(actions)[0]


def test_flat_parallel_env_passes_the_pettingzoo_api_test():
    parallel_api_test(CrowdGeoParallelEnv(3, config=CONFIG, flat_observation=True), num_cycles=20)


def test_supersuit_black_death_accepts_the_flat_env():
    import supersuit  # the `supersuit` extra, in `.[all]`: fails, never skips

    env = supersuit.black_death_v3(CrowdGeoParallelEnv(2, config=CONFIG, flat_observation=True))
    obs, _ = env.reset(seed=0)
    for _ in range(5):  # within the 10-step limit
        obs, *_ = env.step({agent: np.zeros(2, np.float32) for agent in env.agents})
    assert all(isinstance(o, np.ndarray) for o in obs.values())


def _rllib_all_flags(terminations: dict, truncations: dict) -> tuple[bool, bool]:
    """What RLlib's PettingZoo wrapper computes for ``__all__``."""
    return all(terminations.values()), all(truncations.values())


def test_a_robot_ending_on_the_time_limit_step_leaves_an_unambiguous_end():
    # One step long: robot_0 starts on its goal (success on step 1), robot_1 times out.
    env = CrowdGeoParallelEnv(2, config={**CONFIG, "time_limit": 0.4})
    env.reset(seed=0)
    goals = env.sim.robots.goals.copy()
    goals[0] = env.sim.robots.positions[0]
    env.sim.set_robot_goals(goals)
    _, _, terminations, truncations, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert env.agents == []
    assert terminations == {"robot_0": True, "robot_1": False}
    assert truncations == {"robot_0": True, "robot_1": True}
    terminated_all, truncated_all = _rllib_all_flags(terminations, truncations)
    assert terminated_all or truncated_all
    assert infos["robot_0"]["episode_metrics"]["success"]
    assert not infos["robot_0"]["episode_metrics"]["timeout"]
    assert infos["robot_0"]["is_success"] and not infos["robot_0"]["timeout"]
    assert infos["robot_1"]["episode_metrics"]["timeout"]


def test_a_reset_parallel_env_copies_and_pickles():
    import copy
    import pickle

    env = CrowdGeoParallelEnv(2, config=CONFIG)
    env.reset(seed=0)
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    for _ in range(5):
        actions = {agent: np.array([0.3, 0.7]) for agent in env.agents}
        expected = env.step(actions)[0]
        for clone in clones:
            got = clone.step(actions)[0]
            for agent, value in expected.items():
                assert all(np.array_equal(value[k], got[agent][k]) for k in value)
