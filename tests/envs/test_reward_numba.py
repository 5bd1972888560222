"""The compiled intrusion term equals the numpy one, boundary cases included."""

from __future__ import annotations

import numpy as np

from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.reward import intrusion_term, numpy_intrusion_term
from crowdnav_geo.envs.reward_numba import load_intrusion_kernel
from crowdnav_geo.envs.state import CrowdState


def _state(rng: np.random.Generator, humans: int) -> CrowdState:
    return CrowdState.build(
        robot_position=rng.uniform(-2, 2, 2),
        robot_velocity=np.zeros(2),
        robot_radius=float(rng.uniform(0.2, 0.4)),
        preferred_speed=1.0,
        heading=0.0,
        goal=np.array([4.0, 5.0]),
        human_positions=rng.uniform(-3, 3, (humans, 2)),
        human_velocities=np.zeros((humans, 2)),
        human_radii=rng.uniform(0.2, 0.4, humans),
        human_present=np.ones(humans, bool),
    )


def test_kernel_is_available() -> None:
    assert load_intrusion_kernel() is not None, "numba is installed with the test extras"


def test_compiled_term_equals_numpy_on_random_and_boundary_forecasts() -> None:
    rng = np.random.default_rng(0)
    hits = 0
    for case in range(3000):
        humans = int(rng.integers(1, 25))
        state = _state(rng, humans)
        forecast = HumanForecast.empty(humans)
        forecast.mask[:] = rng.random(humans) < 0.8
        spread = rng.uniform(0.3, 4.0)
        dtype = np.float32 if case % 2 else np.float64  # the learned forecasters' and the rest
        forecast.mean = (state.robot_position + rng.normal(0, spread, (12, humans, 2))).astype(
            dtype
        )
        if case % 3 == 0:  # a human exactly at (or a float32 step off) its reach
            k, h = int(rng.integers(12)), int(rng.integers(humans))
            angle = rng.uniform(0, 2 * np.pi)
            reach = state.human_radii[h] + state.robot_radius
            offset = reach * np.array([np.cos(angle), np.sin(angle)])
            forecast.mean[k, h] = (state.robot_position + offset).astype(np.float32)
            if case % 2 == 0:  # float64: also exactly at the reach
                forecast.mean[k, h] = state.robot_position + offset
        value = intrusion_term(state, forecast)
        assert value == numpy_intrusion_term(state, forecast)
        hits += value < 0
    assert 500 < hits < 2900  # both outcomes are exercised
