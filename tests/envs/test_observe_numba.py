"""The compiled clearances and ``crowd`` observation give exactly the numpy ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdnav_geo.envs import CrowdGeoEnv
from crowdnav_geo.envs import observation as observation_module
from crowdnav_geo.envs import state as state_module
from crowdnav_geo.envs.config import PRED_FRAMES, make_env_config
from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.guards import check_observation
from crowdnav_geo.envs.observation import CrowdObservation, make_observation_type
from crowdnav_geo.envs.observe_numba import load_clearance_kernel, load_observe_kernel
from crowdnav_geo.envs.state import CrowdState
from crowdnav_geo.errors import SimulationError


def random_arrays(rng: np.random.Generator, humans: int, case: str) -> dict[str, np.ndarray]:
    """``CrowdState.build`` arrays: positions and speeds partly beyond the clip bounds."""
    positions = rng.normal(0.0, 15.0, (humans, 2))  # range 20 m: some are clipped
    radii = rng.choice([0.25, 0.3, 0.4], humans)
    if case == "ties" and humans >= 4:  # exact ties in clearance: repeated and mirrored humans
        positions = np.round(positions / 5.0) * 5.0
        positions[1], radii[1] = positions[0], radii[0]
        positions[3] = 2.0 * np.array([1.0, -2.0]) - positions[2]  # mirrored about the robot
        radii[3] = radii[2]
    present = rng.random(humans) < 0.7
    if case == "ties":
        present[:4] = True
    if case == "all_absent":
        present[:] = False
    elif case == "all_present":
        present[:] = True
    velocities = rng.normal(0.0, 4.0, (humans, 2))  # max speed 5 m/s: some are clipped
    if case == "nan" and humans:  # the nearest human's speed, and another human's position
        positions[0], radii[0], present[0] = (1.0, -2.0), 0.4, True  # on the robot
        velocities[0, rng.integers(2)] = np.nan
    if case == "nan" and humans > 1:
        odd = rng.integers(1, humans)
        positions[odd, rng.integers(2)], present[odd] = np.nan, True
    return {
        "robot_position": np.array([1.0, -2.0]),
        "robot_velocity": rng.normal(0.0, 4.0, 2),
        "goal": rng.normal(0.0, 30.0, 2),
        "human_positions": positions,
        "human_velocities": velocities,
        "human_radii": radii,
        "human_present": present,
    }


def build(arrays: dict[str, np.ndarray], heading: float) -> CrowdState:
    return CrowdState.build(
        robot_radius=0.3, preferred_speed=1.2, heading=heading, wall_segments=None, **arrays
    )


def random_forecast(rng: np.random.Generator, humans: int, case: str) -> HumanForecast:
    """A forecast of some humans, with means, sigmas and rhos beyond the clip bounds."""
    forecast = HumanForecast(
        mean=rng.normal(0.0, 15.0, (PRED_FRAMES, humans, 2)),
        sigma=np.abs(rng.normal(0.0, 15.0, (PRED_FRAMES, humans, 2))),
        rho=rng.uniform(-1.5, 1.5, (PRED_FRAMES, humans)),
        mask=rng.random(humans) < 0.6,
    )
    if case == "nan" and humans:
        forecast.mean[rng.integers(PRED_FRAMES), rng.integers(humans), 0] = np.nan
    return forecast


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal dtypes, shapes and bytes (so equal values and equal NaN positions)."""
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


CASES = ("some_absent", "all_present", "all_absent", "ties", "nan")


@pytest.fixture
def numpy_only(monkeypatch: pytest.MonkeyPatch):
    """Call the wrapped function with both kernels' loaders returning None."""

    def run(function, *args):
        with monkeypatch.context() as patch:
            patch.setattr(state_module, "load_clearance_kernel", lambda: None)
            patch.setattr(observation_module, "load_observe_kernel", lambda: None)
            return function(*args)

    return run


def test_kernels_are_installed():
    assert load_clearance_kernel() is not None  # numba comes with .[all]: the fast path is tested
    assert load_observe_kernel() is not None


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("humans", [0, 1, 5, 20, 41])
def test_compiled_clearances_equal_numpy_bit_for_bit(case, humans, numpy_only):
    rng = np.random.default_rng(humans * 10 + CASES.index(case))
    for _ in range(20):
        arrays = random_arrays(rng, humans, case)
        fast = build(arrays, 0.5)
        slow = numpy_only(build, arrays, 0.5)
        for name in ("human_offsets", "human_clearance"):
            assert same_bits(getattr(fast, name), getattr(slow, name)), name
        assert np.array_equal(fast.min_clearance, slow.min_clearance, equal_nan=True)
        assert fast.goal_distance == slow.goal_distance
        if case == "nan" and humans > 1:
            assert np.isnan(fast.human_clearance).any() and math.isnan(fast.min_clearance)
        if case == "all_absent" or humans == 0:
            assert fast.min_clearance == math.inf


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("humans", [0, 1, 5, 20, 41])
@pytest.mark.parametrize("max_humans", [1, 3, 10, 30])
@pytest.mark.parametrize("sensor_range", [None, 6.0])
def test_compiled_observation_equals_numpy_bit_for_bit(
    case, humans, max_humans, sensor_range, numpy_only
):
    config = make_env_config(
        "circle_crossing",
        {"observation": {"max_humans": max_humans, "sensor_range": sensor_range}},
    )
    obs_type = CrowdObservation(config)
    rng = np.random.default_rng([humans, max_humans, CASES.index(case)])
    filtered = False
    for trial in range(20):
        state = build(random_arrays(rng, humans, case), rng.uniform(-4.0, 4.0))
        forecast = random_forecast(rng, humans, case) if trial % 2 else HumanForecast.empty(humans)
        fast = obs_type.observe(state, forecast)
        slow = numpy_only(obs_type.observe, state, forecast)
        assert fast.keys() == slow.keys()
        for key in fast:
            assert same_bits(fast[key], slow[key]), key
        shown, nearest = int(fast["human_mask"].sum()), min(max_humans, state.human_present.sum())
        assert shown == nearest if sensor_range is None else shown <= nearest
        filtered |= shown < nearest
        if case == "nan" and humans:
            assert np.isnan(fast["humans"][2:4]).any()  # the nearest human's NaN speed
            with pytest.raises(SimulationError, match="not finite"):
                check_observation(fast, step=1, agent="robot")
        else:
            assert np.isfinite(fast["humans"]).all()
    if sensor_range is not None and humans >= 20 and max_humans >= 10 and case != "all_absent":
        assert filtered  # some humans beyond the sensor range were left out


def test_ties_keep_index_order_and_nan_sorts_after_absent():
    config = make_env_config("circle_crossing", {"observation": {"max_humans": 4}})
    obs_type = CrowdObservation(config)
    robot = np.array([1.0, -2.0])
    offsets = np.array([[3.0, 0.0], [0.0, 3.0], [np.nan, 0.0], [-3.0, 0.0], [1.0, 0.0]])
    arrays = {
        "robot_position": robot,
        "robot_velocity": np.zeros(2),
        "goal": np.zeros(2),
        "human_positions": robot + offsets,
        "human_velocities": np.arange(10.0).reshape(5, 2) / 10.0,
        "human_radii": np.full(5, 0.3),
        "human_present": np.array([True, True, True, True, False]),
    }
    observation = obs_type.observe(build(arrays, 0.0), HumanForecast.empty(5))
    humans = observation["humans"].reshape(4, 6)
    # three tied at 3 m in index order; the absent one (inf) before the present NaN, as argsort
    np.testing.assert_array_equal(humans[:3, 2], np.float32([0.0, 0.2, 0.6]))
    np.testing.assert_array_equal(humans[3, :2], [1.0, 0.0])
    np.testing.assert_array_equal(observation["human_mask"], [1, 1, 1, 1])


@pytest.mark.parametrize("root_above", [True, False])
def test_the_sensor_range_compares_hypot_not_the_root_of_the_squares(root_above, numpy_only):
    rng = np.random.default_rng(5)
    while True:  # an offset whose root of the squares and hypot differ (in the last bit)
        dx, dy = rng.uniform(0.5, 6.0, 2)
        root, hypot = np.sqrt(dx * dx + dy * dy), np.hypot(dx, dy)
        if (root > hypot) == root_above and root != hypot:
            break
    sensor = float(min(root, hypot))  # only one of the two lies within the range
    config = make_env_config("circle_crossing", {"observation": {"sensor_range": sensor}})
    obs_type = CrowdObservation(config)
    arrays = {
        "robot_position": np.zeros(2),
        "robot_velocity": np.zeros(2),
        "goal": np.ones(2),
        "human_positions": np.array([[dx, dy]]),
        "human_velocities": np.zeros((1, 2)),
        "human_radii": np.full(1, 0.3),
        "human_present": np.ones(1, bool),
    }
    state = build(arrays, 0.0)
    fast = obs_type.observe(state, HumanForecast.empty(1))
    slow = numpy_only(obs_type.observe, state, HumanForecast.empty(1))
    assert fast["human_mask"][0] == slow["human_mask"][0] == float(root_above)


def test_negative_zeros_are_clipped_to_the_bound_as_numpy_does(numpy_only):
    obs_type = CrowdObservation(make_env_config("circle_crossing"))
    arrays = random_arrays(np.random.default_rng(2), 3, "all_present")
    arrays["human_radii"] = np.full(3, -0.0)  # bound [0, 2] m: numpy's maximum gives +0.0
    state = CrowdState.build(
        robot_radius=0.3, preferred_speed=-0.0, heading=0.0, wall_segments=None, **arrays
    )
    forecast = random_forecast(np.random.default_rng(3), 3, "")
    forecast.mask[:] = True
    forecast.sigma[:] = -0.0
    fast = obs_type.observe(state, forecast)
    slow = numpy_only(obs_type.observe, state, forecast)
    for key in fast:
        assert same_bits(fast[key], slow[key]), key
    assert not np.signbit(fast["humans"].reshape(-1, 6)[:3, 4]).any()


@pytest.mark.parametrize("env_id_config", [{}, {"observation": {"type": "crowd_walls"}}])
def test_whole_episodes_match_the_numpy_path(env_id_config, numpy_only):
    def episode() -> list[dict[str, np.ndarray]]:
        config = {"num_humans": 7, "forecast": {"name": "constant_velocity"}, **env_id_config}
        env = CrowdGeoEnv(config=config)
        env.reset(seed=3)
        actions = np.random.default_rng(0).uniform(-1.0, 1.0, (80, 2)).astype(np.float32)
        observations = []
        for action in actions:
            observation, _, terminated, truncated, info = env.step(action)
            observations.append({**observation, "clearance": np.float64(info["min_clearance"])})
            if terminated or truncated:
                env.reset()
        return observations

    fast, slow = episode(), numpy_only(episode)
    assert len(fast) == len(slow) == 80
    assert any(o["forecast_mask"].any() for o in fast)
    for a, b in zip(fast, slow, strict=True):
        assert a.keys() == b.keys()
        assert all(same_bits(a[key], b[key]) for key in a)


def test_numpy_is_used_without_numba(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(state_module, "load_clearance_kernel", lambda: None)
    monkeypatch.setattr(observation_module, "load_observe_kernel", lambda: None)
    calls: list[str] = []
    clearances = state_module._clearances
    monkeypatch.setattr(
        state_module, "_clearances", lambda *a: calls.append("state") or clearances(*a)
    )
    obs_type = make_observation_type(make_env_config("circle_crossing"))
    observe_numpy = obs_type._observe_numpy  # type: ignore[attr-defined]
    monkeypatch.setattr(
        obs_type, "_observe_numpy", lambda *a: calls.append("observe") or observe_numpy(*a)
    )
    state = build(random_arrays(np.random.default_rng(0), 6, "some_absent"), 0.0)
    observation = obs_type.observe(state, HumanForecast.empty(6))
    assert calls == ["state", "observe"]
    assert obs_type.space().contains(observation)


def test_unexpected_shapes_fall_back_to_numpy():
    obs_type = CrowdObservation(make_env_config("circle_crossing"))
    state = build(random_arrays(np.random.default_rng(1), 4, "all_present"), 0.0)
    state.human_velocities = state.human_velocities[:3]  # one row short: numpy raises
    with pytest.raises(IndexError):
        obs_type.observe(state, HumanForecast.empty(4))
