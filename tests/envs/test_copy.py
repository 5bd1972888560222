"""Reset envs pickle and deep-copy; the copies replay the original's trajectory and collisions."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401

FAST = {"forecast": {"name": "constant_velocity"}}


def _run(env, actions):
    out = []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, terminated, truncated, info["collision_kind"], info["time"]))
        if terminated or truncated:
            break
    return out


def _same(a, b) -> bool:
    if len(a) != len(b):
        return False
    for (obs_a, *rest_a), (obs_b, *rest_b) in zip(a, b, strict=True):
        if obs_a.keys() != obs_b.keys() or rest_a != rest_b:
            return False
        if not all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a):
            return False
    return True


@pytest.mark.parametrize("env_id", ["CrowdGeo-v0", "CrowdGeo-Corridor-v0", "CrowdGeo-Replay-v0"])
def test_mid_episode_copies_reproduce_trajectory_and_collisions(env_id, data_root):
    collided = 0
    for seed in range(6):
        env = gym.make(env_id, config=FAST).unwrapped
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        actions = [np.array([0.0, 1.0]) + rng.normal(0.0, 0.3, 2) for _ in range(80)]
        before = _run(env, actions[:4])
        if before[-1][2] or before[-1][3]:
            continue
        deep = copy.deepcopy(env)
        pickled = pickle.loads(pickle.dumps(env))
        original = _run(env, actions[4:])
        assert _same(original, _run(deep, actions[4:])), seed
        assert _same(original, _run(pickled, actions[4:])), seed
        collided += original[-1][4] != ""
    assert collided >= 1  # the copies saw the same collisions, not just the same free walks


def test_fresh_replay_env_pickles(data_root):
    env = gym.make("CrowdGeo-Replay-v0", config=FAST)
    clone = pickle.loads(pickle.dumps(env))
    obs, _ = clone.reset(seed=0)
    expected, _ = env.reset(seed=0)
    assert all(np.array_equal(obs[k], expected[k]) for k in obs)
    scenario = type(env.unwrapped.sim.scenario)
    assert scenario.__module__ == "crowdnav_geo.crowd.replay"
    assert pickle.loads(pickle.dumps(scenario)) is scenario


def test_the_default_gnn_env_pickles_after_reset():
    env = gym.make("CrowdGeo-v0")
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    a = env.step(np.array([0.5, 0.5]))[0]
    b = clone.step(np.array([0.5, 0.5]))[0]
    assert all(np.allclose(a[k], b[k]) for k in a)
