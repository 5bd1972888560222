from __future__ import annotations

import gymnasium as gym
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs.config import env_config_from_file, make_env_config
from crowdnav_geo.errors import ConfigError

FAST = {"forecast": {"name": "constant_velocity"}}


def test_config_overrides_reach_the_env():
    env = gym.make("CrowdGeo-v0", config={**FAST, "num_humans": 4, "reward": {"success": 3.0}})
    obs, _ = env.reset(seed=0)
    cfg = env.unwrapped.config
    assert cfg.num_humans == 4 and cfg.reward.success == 3.0
    assert obs["human_mask"].sum() == 4
    env.close()


def test_unknown_key_names_the_key():
    with pytest.raises(ConfigError, match="num_humanz"):
        gym.make("CrowdGeo-v0", config={"num_humanz": 3})
    with pytest.raises(ConfigError, match=r"reward.*sucess"):
        gym.make("CrowdGeo-v0", config={"reward": {"sucess": 1.0}})


def test_unknown_crowd_key_names_the_key():
    with pytest.raises(ConfigError, match="not_a_crowd_key"):
        gym.make("CrowdGeo-v0", config={"crowd": {"not_a_crowd_key": 1}})


def test_bad_values_are_rejected():
    with pytest.raises(ConfigError, match="dt"):
        make_env_config("circle_crossing", {"dt": 0.5})  # longer than a forecaster frame
    with pytest.raises(ConfigError, match="radius"):
        make_env_config("circle_crossing", {"robot": {"radius": -1.0}})
    with pytest.raises(ConfigError, match=r"forecast\.name"):
        gym.make("CrowdGeo-v0", config={"forecast": {"name": "crystal_ball"}})
    with pytest.raises(ConfigError, match=r"observation\.type"):
        gym.make("CrowdGeo-v0", config={"observation": {"type": "pixels"}})


def test_reset_options_change_the_config_and_check_keys():
    env = gym.make("CrowdGeo-v0", config=FAST)
    obs, info = env.reset(seed=0, options={"config": {"num_humans": 3}})
    assert obs["human_mask"].sum() == 3
    assert info["config"]["num_humans"] == 3
    obs, _ = env.reset(seed=0)  # the override persists
    assert obs["human_mask"].sum() == 3
    with pytest.raises(ConfigError, match="time_limitt"):
        env.reset(options={"config": {"time_limitt": 3}})
    with pytest.raises(ConfigError, match="observation"):
        env.reset(options={"config": {"observation": {"max_humans": 3}}})
    with pytest.raises(ConfigError, match="bad_crowd_key"):
        env.reset(options={"config": {"num_humans": 5, "crowd": {"bad_crowd_key": 1}}})
    obs, _ = env.reset(seed=0)  # still usable, with the last good config
    assert obs["human_mask"].sum() == 3
    env.close()


def test_scenario_files_load(tmp_path):
    for path in sorted((crowdnav_geo_root() / "envs").glob("*.toml")):
        cfg = env_config_from_file(path)
        assert cfg.scenario
    bad = tmp_path / "bad.toml"
    bad.write_text("num_humans = 3\nnot_a_key = 1\n")
    with pytest.raises(ConfigError, match=r"bad.toml.*not_a_key"):
        env_config_from_file(bad)
    broken = tmp_path / "broken.toml"
    broken.write_text("num_humans = \n")
    with pytest.raises(ConfigError, match=r"broken.toml.*line 1"):
        env_config_from_file(broken)


def crowdnav_geo_root():
    from pathlib import Path

    return Path(__file__).resolve().parents[2]


def test_gnn_checkpoint_option(tmp_path):
    from crowdnav_geo.errors import CheckpointError
    from crowdnav_geo.forecast.gnn_forecaster import deploy_weights_path

    env = gym.make("CrowdGeo-v0", config={"forecast": {"checkpoint": str(deploy_weights_path())}})
    obs, _ = env.reset(seed=0)
    assert obs["forecast_mask"].sum() == 10
    env.close()
    with pytest.raises(CheckpointError, match="no_such"):
        gym.make("CrowdGeo-v0", config={"forecast": {"checkpoint": str(tmp_path / "no_such.pt")}})
    with pytest.raises(ConfigError, match="only for the gnn"):
        gym.make("CrowdGeo-v0", config={"forecast": {"name": "linear", "checkpoint": "x.pt"}})


def test_warmup_must_keep_frames_aligned():
    with pytest.raises(ConfigError, match="warmup_time"):
        make_env_config("circle_crossing", {"dt": 0.2, "warmup_time": 0.2})
    assert make_env_config("circle_crossing", {"dt": 0.2, "warmup_time": 0.8}).warmup_time == 0.8
