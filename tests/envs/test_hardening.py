"""Bad configs, failed reconfigures, tunnelling bounds and the non-finite guards of the envs."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs.config import (
    MAX_PREFERRED_SPEED_MS,
    EnvConfig,
    RewardConfig,
    RobotConfig,
    crowd_config,
    make_env_config,
)
from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv
from crowdnav_geo.errors import ConfigError, SimulationError
from crowdnav_geo.sim import WALL_THICKNESS_M, AgentKind, World

FAST = {"forecast": {"name": "constant_velocity"}}


def _env(**config):
    return gym.make("CrowdGeo-v0", config={**FAST, **config}).unwrapped


# ---------------------------------------------------------------- item: failed reconfigure
@pytest.mark.parametrize(
    ("bad", "error"),
    [
        ({"num_humans": 500}, SimulationError),  # cannot be spawned
        ({"crowd": {"human_radius": 5.0}}, ConfigError),
        ({"crowd": {"not_a_key": 1}}, ConfigError),
        ({"forecast": {"name": "crystal_ball"}}, ConfigError),
        ({"time_limit": float("inf")}, ConfigError),
    ],
)
def test_a_failed_reconfigure_rolls_back(bad, error):
    env = _env(num_humans=4)
    env.reset(seed=0)
    before = env.config
    with pytest.raises(error):
        env.reset(seed=1, options={"config": bad})
    assert env.config is before
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2))
    obs, _ = env.reset(seed=2)  # a plain reset works again, with the old config
    assert obs["human_mask"].sum() == 4
    env.step(np.zeros(2))


# ---------------------------------------------------------------- item: one source of truth
@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("robot_radius", 0.5),
        ("dt", 0.1),
        ("num_humans", 3),
        ("frame_period", 0.2),
        ("num_robots", 2),
        ("scenario", "corridor"),
    ],
)
def test_crowd_keys_cannot_contradict_the_env(key, value):
    with pytest.raises(ConfigError, match=rf"crowd\.{key}"):
        gym.make("CrowdGeo-v0", config={**FAST, "crowd": {key: value}})
    with pytest.raises(ConfigError, match=rf"crowd\.{key}"):
        CrowdGeoParallelEnv(2, config={**FAST, "crowd": {key: value}})
    env = _env(num_humans=4)
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=rf"crowd\.{key}"):
        env.reset(options={"config": {"crowd": {key: value}}})


def test_crowd_keys_that_repeat_the_env_are_accepted():
    env = _env(num_humans=4, crowd={"robot_radius": 0.3, "dt": 0.4, "num_humans": 4})
    env.reset(seed=0)
    cfg = env.sim.config
    assert (cfg.robot_radius, cfg.dt, cfg.num_humans, cfg.frame_period) == (0.3, 0.4, 4, 0.4)


def test_the_simulation_uses_the_env_radius_and_step():
    env = _env(robot={"radius": 0.25}, dt=0.2)
    env.reset(seed=0)
    assert env.sim.config.robot_radius == 0.25 and env.sim.robots.radii[0] == 0.25
    assert env.sim.config.dt == 0.2
    assert env.state.robot_radius == 0.25


# ---------------------------------------------------------------- item: NaN / inf values
NON_FINITE = [float("nan"), float("inf"), -float("inf")]


@pytest.mark.parametrize("value", NON_FINITE)
@pytest.mark.parametrize(
    "path",
    [
        "goal_tolerance",
        "time_limit",
        "dt",
        "warmup_time",
        "reward.success",
        "reward.time",
        "reward.discomfort_distance",
        "robot.preferred_speed",
        "observation.max_speed",
        "crowd.human_mass",
    ],
)
def test_non_finite_values_name_their_key(path, value):
    *sections, key = path.split(".")
    override: dict = {key: value}
    for section in reversed(sections):
        override = {section: override}
    with pytest.raises(ConfigError, match=key):
        gym.make("CrowdGeo-v0", config={**FAST, **override})


@pytest.mark.parametrize("value", NON_FINITE)
def test_dataclasses_built_directly_reject_non_finite(value):
    with pytest.raises(ConfigError, match="goal_tolerance"):
        EnvConfig(goal_tolerance=value)
    with pytest.raises(ConfigError, match="warmup_time"):
        EnvConfig(warmup_time=value)
    with pytest.raises(ConfigError, match=r"reward\.collision"):
        RewardConfig(collision=value)
    with pytest.raises(ConfigError, match=r"robot\.radius"):
        RobotConfig(radius=value)


def test_history_frames_below_the_forecaster_window_fail_at_make():
    with pytest.raises(ConfigError, match="history_frames"):
        gym.make("CrowdGeo-v0", config={**FAST, "crowd": {"history_frames": 5}})


def test_bad_config_and_options_types():
    with pytest.raises(ConfigError, match="config"):
        gym.make("CrowdGeo-v0", config=[("num_humans", 3)])
    env = _env(num_humans=3)
    with pytest.raises(ConfigError, match="options"):
        env.reset(options=["config"])
    with pytest.raises(ConfigError, match="confg"):
        env.reset(options={"confg": {"num_humans": 2}})
    with pytest.raises(ConfigError, match=r"options\['config'\]"):
        env.reset(options={"config": 3})


# ---------------------------------------------------------------- item: tunnelling and speeds
def test_preferred_speed_is_bounded():
    with pytest.raises(ConfigError, match="preferred_speed"):
        make_env_config("circle_crossing", {"robot": {"preferred_speed": 1e6}})
    with pytest.raises(ConfigError, match="preferred_speed"):
        make_env_config(
            "circle_crossing",
            {
                "robot": {"preferred_speed": MAX_PREFERRED_SPEED_MS + 1},
                "observation": {"max_speed": 20.0},
            },
        )


def test_the_observation_would_clip_the_robot_speed():
    with pytest.raises(ConfigError, match=r"observation\.max_speed"):
        make_env_config("circle_crossing", {"robot": {"preferred_speed": 6.0}})


def test_a_speed_that_would_tunnel_asks_for_more_substeps():
    fast = make_env_config(
        "corridor", {"robot": {"preferred_speed": 10.0}, "observation": {"max_speed": 10.0}}
    )
    with pytest.raises(ConfigError, match=r"physics_substeps to 16"):
        crowd_config(fast)
    with pytest.raises(ConfigError, match="physics_substeps"):
        gym.make(
            "CrowdGeo-Corridor-v0",
            config={**FAST, "robot": {"preferred_speed": 5.0}, "crowd": {"physics_substeps": 1}},
        )
    ok = make_env_config(
        "corridor",
        {
            "robot": {"preferred_speed": 10.0},
            "observation": {"max_speed": 10.0},
            "crowd": {"physics_substeps": 16},
        },
    )
    assert crowd_config(ok).physics_substeps == 16


def _crosses_wall(speed: float, physics_dt: float, offset: float) -> tuple[bool, bool]:
    """Drive a 0.3 m robot at a thin wall at y = 0: (reported a contact, ended beyond it)."""
    world = World(physics_dt)
    world.add_walls(np.array([[[-5.0, 0.0], [5.0, 0.0]]]))
    start = -(0.3 + WALL_THICKNESS_M) - 0.01 - offset
    world.add_agents(AgentKind.ROBOT, np.array([[0.0, start]]), np.array([0.3]), np.array([80.0]))
    hit = False
    for _ in range(round(2.0 / physics_dt)):
        world.advance(np.array([speed * 1j]), np.zeros(1, complex))
        hit |= any(c.kind == "robot-wall" for c in world.pop_collisions())
    beyond = world.read_state()[0][0, 1] > 0.0
    return hit, beyond


def test_the_fastest_allowed_robot_never_passes_a_wall():
    # At the bound (default 0.1 s sub-step: 3 m/s), every start phase reports the wall and stays.
    config = make_env_config("corridor", {"robot": {"preferred_speed": 3.0}})
    crowd = crowd_config(config)
    for offset in np.linspace(0.0, 3.0 * crowd.physics_dt, 40, endpoint=False):
        hit, beyond = _crosses_wall(3.0, crowd.physics_dt, float(offset))
        assert hit and not beyond, offset
    # ...while twice as fast with one sub-step passes it on some starts (why the bound exists).
    outcomes = [_crosses_wall(10.0, 0.1, float(o)) for o in np.linspace(0.0, 1.0, 40)]
    assert any(beyond for _, beyond in outcomes)


# ---------------------------------------------------------------- item: non-finite guards
def test_a_non_finite_forecast_is_never_returned(monkeypatch):
    env = _env(num_humans=4)
    env.reset(seed=0)

    def broken() -> HumanForecast:
        forecast = HumanForecast.empty(4)
        forecast.mask[:] = True
        forecast.sigma[:, 2] = np.inf  # an overflowing sigma, as a diverging network gives
        return forecast

    monkeypatch.setattr(env, "_compute_forecast", broken)
    with pytest.raises(SimulationError, match=r"step 1: .*human 2"):
        env.step(np.zeros(2))


def test_a_non_finite_observation_is_never_returned(monkeypatch):
    env = _env(num_humans=4)
    env.reset(seed=0)
    original = env._observation_type.observe

    def broken(state, forecast):
        observation = original(state, forecast)
        observation["humans"][7] = np.nan  # slot 1, vx
        return observation

    monkeypatch.setattr(env._observation_type, "observe", broken)
    with pytest.raises(SimulationError, match=r"step 1: .*humans\[7\].*slot 1"):
        env.step(np.zeros(2))


def test_a_non_finite_state_names_the_body_and_step(monkeypatch):
    env = _env(num_humans=4)
    env.reset(seed=0)
    env.step(np.zeros(2))
    sim = env.sim
    sim._velocities[2] = complex(math.nan, 0.0)  # human 1 (NaN spreads through the forces)
    with pytest.raises(SimulationError, match=r"step 2: .*human \d+ became NaN"):
        env.step(np.zeros(2))


# ---------------------------------------------------------------- item: actions
class _Opaque:
    pass


@pytest.mark.parametrize("kind", ["holonomic", "unicycle", "discrete"])
@pytest.mark.parametrize(
    "action",
    [
        np.array([0.5 + 0.5j, 0.1]),
        [1j, 0.0],
        3 + 0j,
        "ab",
        "1",
        ["0.5", "0.5"],
        {"vx": 1.0, "vy": 0.0},
        _Opaque(),
        [[0.1], [0.2, 0.3]],
        np.array([True, False]),
        None,
    ],
)
def test_actions_that_are_not_real_numbers_raise(kind, action):
    from crowdnav_geo.envs.action import InvalidActionError

    env = _env(num_humans=2, action={"type": kind})
    env.reset(seed=0)
    with pytest.raises(InvalidActionError):
        env.step(action)


def test_a_binary_scenario_file_is_a_config_error_naming_it(tmp_path):
    from crowdnav_geo.envs.config import env_config_from_file

    path = tmp_path / "scene.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    with pytest.raises(ConfigError, match=r"scene\.toml"):
        env_config_from_file(path)


def test_warmup_time_is_bounded():
    from crowdnav_geo.envs.config import MAX_WARMUP_S

    with pytest.raises(ConfigError, match="warmup_time"):
        make_env_config("circle_crossing", {"warmup_time": MAX_WARMUP_S + 0.4})
    assert make_env_config("circle_crossing", {"warmup_time": 3.2}).warmup_time == 3.2
