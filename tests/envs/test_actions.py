from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs.action import InvalidActionError, make_action_type
from crowdnav_geo.envs.config import make_env_config

FAST = {"forecast": {"name": "constant_velocity"}}


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [-np.inf, 1.0]])
def test_non_finite_action_is_an_error(bad):
    env = gym.make("CrowdGeo-v0", config=FAST)
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="finite"):
        env.step(np.array(bad, dtype=np.float32))
    env.close()


def test_wrong_shape_action_is_an_error():
    action = make_action_type(make_env_config())
    with pytest.raises(InvalidActionError, match="shape"):
        action.velocity(np.zeros(3), 0.0)


def test_out_of_range_holonomic_action_is_clipped_to_the_unit_disc():
    action = make_action_type(make_env_config())
    vx, vy, heading = action.velocity(np.array([5.0, 5.0]), 0.0)
    assert math.hypot(vx, vy) == pytest.approx(1.0)
    assert vx == pytest.approx(vy)
    assert heading == pytest.approx(math.pi / 4)
    vx, vy, _ = action.velocity(np.array([0.3, -0.4]), 0.0)
    assert (vx, vy) == pytest.approx((0.3, -0.4))
    vx, vy, kept = action.velocity(np.zeros(2), 1.25)
    assert (vx, vy, kept) == (0.0, 0.0, 1.25)


def test_robot_moves_at_the_commanded_velocity():
    env = gym.make("CrowdGeo-v0", config={**FAST, "num_humans": 0})
    env.reset(seed=0)
    start = env.unwrapped.state.robot_position.copy()
    env.step(np.array([0.6, 0.0], np.float32))
    moved = env.unwrapped.state.robot_position - start
    assert moved == pytest.approx([0.6 * 0.4, 0.0], abs=0.02)
    env.close()


def test_unicycle_turns_then_drives():
    cfg = make_env_config("circle_crossing", {"action": {"type": "unicycle"}})
    action = make_action_type(cfg)
    vx, vy, heading = action.velocity(np.array([1.0, 1.0]), 0.0)
    assert heading == pytest.approx(cfg.robot.max_turn_rate * cfg.dt)
    assert math.hypot(vx, vy) == pytest.approx(cfg.robot.preferred_speed)
    vx, vy, _ = action.velocity(np.array([-1.0, 0.0]), 0.0)
    assert (vx, vy) == (0.0, 0.0)


def test_discrete_actions():
    cfg = make_env_config("circle_crossing", {"action": {"type": "discrete"}})
    action = make_action_type(cfg)
    assert action.space().n == 81
    assert action.velocity(0, 0.3)[:2] == (0.0, 0.0)
    vx, vy, _ = action.velocity(np.int64(1 + 4 * 16 + 4), 0.0)  # fastest, heading 90 deg
    assert (vx, vy) == pytest.approx((0.0, 1.0), abs=1e-12)
    with pytest.raises(InvalidActionError, match="out of range"):
        action.velocity(81, 0.0)
    with pytest.raises(InvalidActionError):
        action.velocity(0.5, 0.0)
    env = gym.make("CrowdGeo-v0", config={**FAST, "action": {"type": "discrete"}})
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


def test_step_after_the_end_raises_reset_needed():
    env = gym.make("CrowdGeo-v0", config={**FAST, "time_limit": 0.8, "num_humans": 0})
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
    assert truncated and not terminated and info["timeout"]
    assert info["episode_metrics"]["timeout"]
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2, np.float32))
    env.reset()
    env.step(np.zeros(2, np.float32))
    env.close()


def test_step_before_reset_raises_reset_needed():
    env = gym.make("CrowdGeo-v0", config=FAST)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(gym.error.ResetNeeded):
        env.unwrapped.step(np.zeros(2, np.float32))
    env.close()
