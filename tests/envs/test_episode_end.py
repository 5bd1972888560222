"""Collision and success detection on hand-built scenes with known answers."""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.crowd.layout import ScenarioLayout
from crowdnav_geo.crowd.scenarios import Scenario, register_scenario


@register_scenario
class FixedSceneScenario(Scenario):
    """A scene given literally by the test (class attributes set before reset)."""

    name = "test_fixed_scene"
    human_starts: ClassVar[np.ndarray] = np.zeros((0, 2))
    walls: ClassVar[np.ndarray] = np.zeros((0, 2, 2))
    robot_start: ClassVar[np.ndarray] = np.array([0.0, 0.0])
    robot_goal: ClassVar[np.ndarray] = np.array([8.0, 0.0])

    def generate(self, rng, num_humans, num_robots):
        cls = type(self)
        return ScenarioLayout(
            walls=cls.walls,
            human_starts=cls.human_starts.copy(),
            human_goals=cls.human_starts.copy(),  # standing pedestrians: goal = start
            robot_starts=cls.robot_start[None].copy(),
            robot_goals=cls.robot_goal[None].copy(),
        )


def scene_env(humans, walls=None, goal=(8.0, 0.0)):
    FixedSceneScenario.human_starts = np.asarray(humans, dtype=float).reshape(-1, 2)
    FixedSceneScenario.walls = (
        np.zeros((0, 2, 2)) if walls is None else np.asarray(walls, dtype=float)
    )
    FixedSceneScenario.robot_goal = np.asarray(goal, dtype=float)
    config = {
        "scenario": "test_fixed_scene",
        "num_humans": len(FixedSceneScenario.human_starts),
        "forecast": {"name": "constant_velocity"},
        "crowd": {"robot_visible": False, "new_goal_on_arrival": False},
    }
    return gym.make("CrowdGeo-v0", config=config)


def drive(env, action, max_steps=40):
    env.reset(seed=0)
    for step in range(1, max_steps + 1):
        _, reward, terminated, truncated, info = env.step(np.asarray(action, np.float32))
        if terminated or truncated:
            return step, reward, terminated, truncated, info
    raise AssertionError("episode did not end")


def test_pedestrian_on_the_path_is_hit_at_the_known_step():
    # Robot (r = 0.3) at the origin drives +x at 1 m/s; a standing pedestrian (r = 0.3) at
    # x = 2.1 m is touched when the robot has moved 1.5 m, at t = 1.5 s, inside step 4 (1.2-1.6 s).
    env = scene_env([[2.1, 0.0]])
    step, reward, terminated, truncated, info = drive(env, [1.0, 0.0])
    assert (step, terminated, truncated) == (4, True, False)
    assert info["collision"] and not info["is_success"]
    assert info["collision_kind"] == "robot-human"
    assert info["rewards"]["collision"] == -1.0
    assert info["episode_metrics"]["collision"]
    weights = env.unwrapped.config.reward
    expected = sum(getattr(weights, name) * value for name, value in info["rewards"].items())
    assert reward == pytest.approx(expected) and reward < 0.0
    env.close()


def test_pedestrian_beside_the_path_is_not_hit():
    env = scene_env([[2.1, 0.7]], goal=(4.0, 0.0))  # 0.7 m off the line: 0.1 m of clearance
    _step, _, terminated, _, info = drive(env, [1.0, 0.0])
    assert terminated and info["is_success"] and not info["collision"]
    assert info["episode_metrics"]["min_separation"] == pytest.approx(0.1, abs=0.02)
    assert info["episode_metrics"]["discomfort_frequency"] > 0.0
    env.close()


def test_wall_contact_is_a_collision():
    # A wall segment across the path at x = 1.0 m (pymunk radius 0.05 m): contact when the robot
    # centre reaches x = 0.65 m, at t = 0.65 s, inside step 2 (0.4-0.8 s).
    env = scene_env([], walls=[[[1.0, -2.0], [1.0, 2.0]]])
    step, _, terminated, _, info = drive(env, [1.0, 0.0])
    assert (step, terminated) == (2, True)
    assert info["collision"] and info["collision_kind"] == "robot-wall"
    env.close()


def test_success_at_the_known_step():
    # 4 m at 1 m/s, goal tolerance 0.3 m: after 10 steps (4.0 m) the robot is on the goal; after 9
    # (3.6 m) it is 0.4 m away, so success comes on step 10.
    env = scene_env([], goal=(4.0, 0.0))
    step, _reward, terminated, truncated, info = drive(env, [1.0, 0.0])
    assert (step, terminated, truncated) == (10, True, False)
    assert info["is_success"] and info["rewards"]["success"] == 1.0
    summary = info["episode_metrics"]
    assert summary["success"] and summary["nav_time"] == pytest.approx(4.0)
    assert summary["path_length"] == pytest.approx(4.0, abs=0.05)
    env.close()
