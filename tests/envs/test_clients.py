"""What RL libraries need from the envs: Box observations for RLlib, SB3's progress bar deps."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from crowdnav_geo.envs.rllib import rllib_env, rllib_parallel_env
from crowdnav_geo.errors import ConfigError

FAST = {"num_humans": 3, "forecast": {"name": "constant_velocity"}, "time_limit": 2.0}


def test_rllib_single_env_creator_gives_a_box():
    env = rllib_env({"id": "CrowdGeo-v0", "config": FAST})
    assert isinstance(env.observation_space, spaces.Box)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(np.zeros(2, np.float32))
    assert env.observation_space.contains(obs)


def test_rllib_parallel_env_creator_gives_boxes_and_ends_cleanly():
    env = rllib_parallel_env({"num_robots": 2, "config": FAST})
    assert all(isinstance(env.observation_space(a), spaces.Box) for a in env.possible_agents)
    obs, _ = env.reset(seed=0)
    ended = False
    while env.agents:
        obs, _, terminations, truncations, _ = env.step({a: np.zeros(2) for a in env.agents})
        for agent, value in obs.items():
            assert env.observation_space(agent).contains(value)
        if not env.agents:  # RLlib's wrapper sets __all__ from exactly these dicts
            ended = all(terminations.values()) or all(truncations.values())
    assert ended


def test_rllib_creators_reject_unknown_keys():
    with pytest.raises(ConfigError, match="num_robot"):
        rllib_parallel_env({"num_robot": 2})
    with pytest.raises(ConfigError, match="env_id"):
        rllib_env({"env_id": "CrowdGeo-v0"})


def test_the_all_extra_installs_what_sb3_progress_bar_needs():
    root = Path(__file__).resolve().parents[2]
    extras = tomllib.loads((root / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    names = {item.split(">")[0].split("[")[0] for item in extras["all"]}
    assert {"rich", "tqdm"} <= names
    from stable_baselines3.common.callbacks import ProgressBarCallback

    ProgressBarCallback()  # raises ImportError without tqdm and rich
