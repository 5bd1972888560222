from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import crowdnav_geo
from crowdnav_geo.registration import ENV_SPECS, register_envs

ENV_IDS = sorted(ENV_SPECS)


@pytest.fixture(autouse=True)
def _data(data_root):  # replay ids need ETH/UCY; the fixture fails loudly without it
    return data_root


def test_every_id_is_registered_once():
    assert {
        "CrowdGeo-v0",
        "CrowdGeo-Corridor-v0",
        "CrowdGeo-Doorway-v0",
        "CrowdGeo-Replay-v0",
    } <= set(ENV_IDS)
    before = {env_id: gym.spec(env_id) for env_id in ENV_IDS}
    register_envs()
    assert all(gym.spec(env_id) is before[env_id] for env_id in ENV_IDS)
    assert crowdnav_geo.__version__


def test_module_colon_id_imports_the_package():
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'crowdnav_geo' not in sys.modules\n"
        "env = gym.make('crowdnav_geo:CrowdGeo-v0', config={'forecast': {'name': 'none'}})\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(sorted(obs))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert "forecasts" in out.stdout


def test_default_env_matches_the_documented_defaults():
    env = gym.make("CrowdGeo-v0")
    cfg = env.unwrapped.config
    assert (cfg.scenario, cfg.num_humans, cfg.dt) == ("circle_crossing", 10, 0.4)
    assert (cfg.robot.radius, cfg.robot.preferred_speed) == (0.3, 1.0)
    assert cfg.forecast.name == "gnn"
    assert cfg.action.type == "holonomic"
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    gym_check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env_without_warnings(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_rollouts_are_identical(env_id, deep_equal):
    envs = [gym.make(env_id), gym.make(env_id)]
    results = []
    for env in envs:
        obs, info = env.reset(seed=123)
        env.action_space.seed(7)
        trace = [(obs, info)]
        for _ in range(25):
            step = env.step(env.action_space.sample())
            trace.append(step)
            if step[2] or step[3]:
                obs, info = env.reset()
                trace.append((obs, info))
        results.append(trace)
        env.close()
    assert deep_equal(results[0], results[1])
