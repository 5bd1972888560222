"""The parameter-shared multi-robot PPO example: robots that leave, a short run, the team table."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "train_multi_robot.py"
CONFIG = {"num_humans": 3, "time_limit": 12.0, "forecast": {"name": "constant_velocity"}}


@pytest.fixture(scope="module")
def example():
    import supersuit  # noqa: F401  (the `supersuit` extra, in `.[all]`: fails, never skips)

    spec = importlib.util.spec_from_file_location("train_multi_robot", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_done_robots_stay_with_zero_observations_until_the_team_is_done(example):
    env = example.KeepDoneRobots(CrowdGeoParallelEnv(2, config=CONFIG, flat_observation=True))
    observations, _ = env.reset(seed=3)
    assert set(observations) == {"robot_0", "robot_1"}
    left_early = gone = False
    for _ in range(200):
        # robot_0 runs at full speed to its goal, robot_1 strolls out of its way until the limit
        actions = {
            "robot_0": np.array([0.0, 1.0], np.float32),
            "robot_1": np.array([0.3, 0.0], np.float32),
        }
        observations, rewards, terms, truncs, _ = env.step(actions)
        assert set(observations) == set(rewards) == {"robot_0", "robot_1"}
        if gone and env.env.agents:  # robot_0 left on an earlier step, robot_1 still walks
            left_early = True
            assert not np.any(observations["robot_0"])  # zero observation while waiting
            assert rewards["robot_0"] == 0.0 and not terms["robot_0"]
        gone = "robot_0" not in env.env.agents
        if all(terms.values()) or all(truncs.values()):
            break
    assert left_early
    assert env.agents == []


def test_training_smoke_run_prints_the_team_table(example, capsys):
    argv = ["--robots", "2", "--humans", "3", "--timesteps", "1024", "--n-steps", "128"]
    result = example.main([*argv, "--n-envs", "1", "--eval-episodes", "2"])
    assert result["timesteps"] >= 1024
    assert 0.0 <= result["team_success"] <= 1.0 and result["episodes"] == 2
    assert result["robots"]["episodes"] == 4  # 2 robots x 2 episodes
    out = capsys.readouterr().out
    assert "| per robot |" in out and "team: every robot succeeded" in out
