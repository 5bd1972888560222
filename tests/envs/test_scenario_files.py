"""The scenario files in envs/: from Python (gym.make) and from `crowdgeo env eval --config`."""

from __future__ import annotations

import tomllib
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.cli import main
from crowdnav_geo.config import config_to_dict
from crowdnav_geo.envs import env_config_from_file
from crowdnav_geo.envs.cli import env_id_for_preset, resolve_env
from crowdnav_geo.envs.config import PRESETS, env_overrides, make_env_config
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv
from crowdnav_geo.errors import ConfigError

SCENARIO_FILES = sorted((Path(__file__).resolve().parents[2] / "envs").glob("*.toml"))


def test_presets_map_to_their_ids() -> None:
    assert env_id_for_preset("circle_crossing") == "CrowdGeo-v0"
    assert env_id_for_preset("doorway") == "CrowdGeo-Doorway-v0"
    assert env_id_for_preset("no_such_preset") is None


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.name)
def test_gym_make_takes_a_scenario_file(path: Path, data_root: Path) -> None:
    config = env_config_from_file(path)
    preset = tomllib.loads(path.read_text()).get("preset", "circle_crossing")
    assert config.scenario == PRESETS[preset]["scenario"]
    for env_id in (env_id_for_preset(preset) or "CrowdGeo-v0", "CrowdGeo-Corridor-v0"):
        env = gym.make(env_id, config=config)
        built = env.unwrapped.config  # type: ignore[attr-defined]
        assert built == config and built is not config  # used as it is, as a copy
        observation, _ = env.reset(seed=0)
        assert env.observation_space.contains(observation)
        env.step(np.zeros(2, np.float32))
        env.close()
    # the plain-dict form, as passed on to sub-processes, builds the same config on any preset
    assert make_env_config("corridor", env_overrides(config)) == config
    assert config_to_dict(make_env_config("doorway", config)) == config_to_dict(config)


def test_vector_env_takes_a_scenario_file() -> None:
    path = next(p for p in SCENARIO_FILES if p.name == "doorway.toml")
    config = env_config_from_file(path)
    envs = BatchedForecastVectorEnv(2, config=config)
    assert all(e.config.scenario == "doorway" for e in envs.envs)
    envs.close()


def test_env_eval_runs_the_files_preset(capsys: pytest.CaptureFixture[str]) -> None:
    path = next(p for p in SCENARIO_FILES if p.name == "doorway.toml")
    args = ["env", "eval", "--episodes", "1", "--forecasters", "none", "--config", str(path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert out.startswith("CrowdGeo-Doorway-v0 (scenario doorway,")
    assert "| predictive + none |" in out


def test_env_eval_rejects_an_env_of_another_preset(capsys: pytest.CaptureFixture[str]) -> None:
    path = next(p for p in SCENARIO_FILES if p.name == "doorway.toml")
    env_id, overrides = resolve_env("CrowdGeo-Doorway-v0", str(path))
    assert env_id == "CrowdGeo-Doorway-v0"
    assert make_env_config("doorway", overrides) == env_config_from_file(path)
    with pytest.raises(ConfigError, match="names preset 'doorway'"):
        resolve_env("CrowdGeo-v0", str(path))
    assert main(["env", "eval", "--env", "CrowdGeo-v0", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("crowdgeo: error: --env CrowdGeo-v0 runs preset 'circle_crossing'")
    assert "Traceback" not in err


def test_env_eval_runs_a_preset_without_an_id(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(PRESETS, "only_here", {"scenario": "corridor", "num_humans": 3})
    path = tmp_path / "other.toml"
    path.write_text('preset = "only_here"\nnum_humans = 4\n')
    env_id, overrides = resolve_env(None, str(path))
    assert env_id == "CrowdGeo-v0"
    built = make_env_config("circle_crossing", overrides)
    assert built == env_config_from_file(path)
    assert (built.scenario, built.num_humans) == ("corridor", 4)


def test_a_file_without_preset_overrides_the_given_env(tmp_path: Path) -> None:
    path = tmp_path / "five.toml"
    path.write_text("num_humans = 5\n")
    assert resolve_env("CrowdGeo-Corridor-v0", str(path)) == (
        "CrowdGeo-Corridor-v0",
        {"num_humans": 5},
    )
    assert resolve_env(None, str(path)) == ("CrowdGeo-v0", {"num_humans": 5})
    with pytest.raises(ConfigError, match="not a registered id"):
        resolve_env("CrowdGeo-Nowhere-v0", None)
