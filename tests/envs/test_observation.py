from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs import FlattenCrowdObservation
from crowdnav_geo.envs.config import make_env_config
from crowdnav_geo.envs.forecasting import HumanForecast, fill_history
from crowdnav_geo.envs.observation import CrowdObservation, unflatten
from crowdnav_geo.envs.state import CrowdState

FAST = {"forecast": {"name": "constant_velocity"}}


def make_state(human_positions, present=None, velocities=None):
    humans = np.asarray(human_positions, dtype=float).reshape(-1, 2)
    n = len(humans)
    return CrowdState.build(
        robot_position=np.array([1.0, 1.0]),
        robot_velocity=np.array([0.5, 0.0]),
        robot_radius=0.3,
        preferred_speed=1.0,
        heading=0.0,
        goal=np.array([4.0, 5.0]),
        human_positions=humans,
        human_velocities=np.zeros((n, 2)) if velocities is None else velocities,
        human_radii=np.full(n, 0.3),
        human_present=np.ones(n, bool) if present is None else np.asarray(present),
    )


def test_nearest_first_padding_and_masks():
    cfg = make_env_config("circle_crossing", {"observation": {"max_humans": 3}})
    obs_type = CrowdObservation(cfg)
    state = make_state([[5, 1], [2, 1], [1, 3], [1.5, 1]], present=[True, True, True, False])
    forecast = HumanForecast.empty(4)
    forecast.mean[:] = state.human_positions[None] + 0.1
    forecast.sigma[:] = 0.2
    forecast.mask[:] = [True, False, True, True]
    flat = obs_type.observe(state, forecast)
    assert obs_type.space().contains(flat)
    assert all(value.ndim == 1 for value in flat.values())
    obs = unflatten(flat)
    np.testing.assert_allclose(obs["robot"][:4], [3, 4, 0.5, 0])
    np.testing.assert_allclose(obs["humans"][:, :2], [[1, 0], [0, 2], [4, 0]])  # nearest first
    np.testing.assert_array_equal(obs["human_mask"], [1, 1, 1])
    np.testing.assert_array_equal(obs["forecast_mask"], [0, 1, 1])
    assert not obs["forecasts"][0].any()
    np.testing.assert_allclose(obs["forecasts"][1, :, :2], np.tile([0.1, 2.1], (12, 1)), atol=1e-6)
    np.testing.assert_allclose(obs["forecasts"][2, :, 2:4], 0.2, atol=1e-6)

    few = unflatten(obs_type.observe(make_state([[2, 1]]), HumanForecast.empty(1)))
    np.testing.assert_array_equal(few["human_mask"], [1, 0, 0])
    assert not few["humans"][1:].any()


def test_fill_history_repeats_first_known_position():
    positions = np.zeros((8, 3, 2))
    present = np.zeros((8, 3), bool)
    positions[5:, 0] = [[1, 1], [2, 2], [3, 3]]
    present[5:, 0] = True
    positions[:, 1] = np.arange(8)[:, None]
    present[:, 1] = True
    present[3, 1] = False  # a gap ends a walk: frames 0-3 are not slot 1's history
    positions[:, 2] = 1e6  # never present (parked far away): zeroed
    filled, mask = fill_history(positions, present, mode="repeat")
    np.testing.assert_array_equal(filled[:6, 0], np.tile([1, 1], (6, 1)))
    np.testing.assert_array_equal(filled[6:, 0], [[2, 2], [3, 3]])
    np.testing.assert_array_equal(filled[:4, 1, 0], [4.0] * 4)  # the new walk's first position
    assert not filled[:, 2].any()
    walked, _ = fill_history(positions, present)  # the default: "extrapolate"
    np.testing.assert_array_equal(walked[:, 0, 0], [-4, -3, -2, -1, 0, 1, 2, 3])
    np.testing.assert_array_equal(walked[:, 1, 0], np.arange(8))  # the new walk, extrapolated
    assert not walked[:, 2].any()
    np.testing.assert_array_equal(mask, [True, True, False])


@pytest.mark.parametrize("forecaster", ["none", "constant_velocity", "oracle", "gnn"])
def test_forecasters_by_name(forecaster):
    env = gym.make("CrowdGeo-v0", config={"forecast": {"name": forecaster}, "num_humans": 5})
    obs, _ = env.reset(seed=1)
    for _ in range(3):
        obs, *_ = env.step(np.zeros(2, np.float32))
    assert env.observation_space.contains(obs)
    obs = unflatten(obs)
    if forecaster == "none":
        assert not obs["forecast_mask"].any() and not obs["forecasts"].any()
    else:
        assert obs["forecast_mask"].sum() == 5
        # the first predicted frame lies near the human's current position (within 1 s of walking)
        step = np.linalg.norm(obs["forecasts"][:5, 0, :2] - obs["humans"][:5, :2], axis=-1)
        assert step.max() < 1.0
    env.close()


@pytest.mark.parametrize(("humans", "exact_frames"), [(1, 12), (4, 3)])
def test_oracle_forecast_equals_the_future(humans, exact_frames):
    """The look-ahead copy matches the world until pedestrians touch (it resolves no contacts)."""
    config = {"forecast": {"name": "oracle"}, "num_humans": humans}
    config["crowd"] = {"robot_visible": False}
    env = gym.make("CrowdGeo-v0", config=config)
    env.reset(seed=3)
    predicted = env.unwrapped.forecast.mean.copy()
    actual = []
    for _ in range(12):
        env.step(np.zeros(2, np.float32))
        actual.append(env.unwrapped.state.human_positions.copy())
    actual = np.stack(actual)
    in_scene = np.abs(actual).max(axis=-1) < 5.0e3  # a pedestrian that left is parked far away
    np.testing.assert_allclose(
        predicted[:exact_frames][in_scene[:exact_frames]],
        actual[:exact_frames][in_scene[:exact_frames]],
        atol=1e-6,
    )
    env.close()


def test_flatten_wrapper():
    env = FlattenCrowdObservation(gym.make("CrowdGeo-v0", config=FAST))
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (8 + 60 + 10 + 600 + 10,)
    assert env.observation_space.contains(obs)
    inner = env.unwrapped._observe()
    np.testing.assert_array_equal(obs[env.slices["humans"]], inner["humans"])
    env.close()


def test_wall_segments_nearest_first():
    from crowdnav_geo.envs.observation import CrowdWallsObservation

    cfg = make_env_config("corridor", {"observation": {"max_walls": 2}})
    obs_type = CrowdWallsObservation(cfg)
    walls = np.array([[[0, 5], [10, 5]], [[0, -2], [10, -2]], [[-9, -9], [-9, 9]]], float)
    state = make_state([[2, 1]])
    state.wall_segments = walls
    obs = obs_type.observe(state, HumanForecast.empty(1))
    assert obs_type.space().contains(obs)
    # robot at (1, 1): the y = -2 wall is 3 m away, the y = 5 wall 4 m, the x = -9 wall 10 m
    np.testing.assert_allclose(obs["walls"].reshape(2, 4), [[-1, -3, 9, -3], [-1, 4, 9, 4]])
    np.testing.assert_array_equal(obs["wall_mask"], [1, 1])


def test_corridor_observes_walls_and_the_planner_avoids_them():
    from crowdnav_geo.policies import PredictivePlanner

    env = gym.make("CrowdGeo-Corridor-v0", config={"num_humans": 0, **FAST})
    obs, _ = env.reset(seed=0)
    assert obs["wall_mask"].sum() >= 2
    planner = PredictivePlanner()
    kinds = set()
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminated, truncated, info = env.step(planner.act(obs))
            if terminated or truncated:
                kinds.add(info["collision_kind"])
                break
    assert "robot-wall" not in kinds
    env.close()


def test_warmup_fills_the_forecaster_history():
    crowd = {"burn_in": 0.0}  # the warm-up alone (the robot waiting) fills the history
    env = gym.make(
        "CrowdGeo-v0", config={**FAST, "num_humans": 4, "warmup_time": 3.2, "crowd": crowd}
    )
    _, info = env.reset(seed=0)
    assert info["time"] == 0.0
    _, present = env.unwrapped.sim.history.last(8)
    assert present.all()
    _, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert info["time"] == pytest.approx(0.4)
    env.close()


def test_intrusion_term_takes_the_earliest_intruded_step():
    from crowdnav_geo.envs.reward import intrusion_term

    state = make_state([[3, 1], [1, 4]])  # robot at (1, 1), radius 0.3; humans radius 0.3
    forecast = HumanForecast.empty(2)
    forecast.mean[:] = state.human_positions[None]
    forecast.mask[:] = True
    assert intrusion_term(state, forecast) == 0.0
    forecast.mean[2, 0] = [1.5, 1.0]  # 0.5 m < 0.6 m from the robot at k = 2 (1.2 s ahead)
    forecast.mean[5, 1] = [1.0, 1.2]
    assert intrusion_term(state, forecast) == -(0.5**3)
    forecast.mask[0] = False  # only the later intrusion remains
    assert intrusion_term(state, forecast) == -(0.5**6)


def _same_states(fast: CrowdState, slow: CrowdState) -> None:
    import dataclasses

    for field in dataclasses.fields(CrowdState):
        a, b = getattr(fast, field.name), getattr(slow, field.name)
        assert type(a) is type(b), field.name
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape, field.name
            assert a.tobytes() == b.tobytes(), field.name
        else:
            assert a == b, field.name


@pytest.mark.parametrize("compiled", [True, False])
def test_the_env_snapshot_equals_build_of_the_same_rows(compiled, monkeypatch):
    from crowdnav_geo.envs import state as state_module

    if not compiled:  # the stand-in without numba goes through build itself
        monkeypatch.setattr(state_module, "load_clearance_kernel", lambda: None)
    env = gym.make("CrowdGeo-v0", config={"num_humans": 6, **FAST}).unwrapped
    env.reset(seed=4)
    cfg = env.config.robot
    away = 0
    for action in np.random.default_rng(4).uniform(-0.3, 0.3, (40, 2)):
        _, _, terminated, truncated, _ = env.step(action)
        agents = env.sim.agent_arrays()
        walls = env.sim.wall_segments
        fast = CrowdState.of_robot(agents, 0, cfg.radius, cfg.preferred_speed, 0.5, walls)
        slow = CrowdState.build(
            agents.positions[0], agents.velocities[0], cfg.radius, cfg.preferred_speed, 0.5,
            agents.robot_goals[0], agents.positions[1:], agents.velocities[1:],
            agents.human_radii, agents.human_present, walls,
        )  # fmt: skip
        _same_states(fast, slow)
        away = max(away, int(np.count_nonzero(~agents.human_present)))
        if terminated or truncated:
            env.reset(seed=5)
    assert away  # some steps had humans away (inf clearance)
