"""The compiled arrivals and departures give the numpy update's results to the last bit."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from crowdnav_geo.crowd import CrowdSimulation, behavior, make_scenario
from crowdnav_geo.crowd.behavior_numba import (
    ARRIVALS,
    DONE,
    NOT_HANDLED,
    SLACK,
    load_events_kernel,
)
from crowdnav_geo.crowd.scenarios import CircleCrossingScenario, compiled_exit_region

STATE = ("goals", "desired_speeds", "_present", "_passing", "_left_at", "_entry", "_origins")


def test_numba_is_there_so_the_compiled_path_is_tested():
    assert load_events_kernel() is not None


def _paired_updates(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """Run every update twice, numpy first on a copy of the state; count the differences."""
    update = behavior.GoalSeekingBehavior.update
    seen = {"updates": 0, "differences": 0, "compiled": 0}

    def both(self: behavior.GoalSeekingBehavior, state: behavior.AgentState, rng) -> None:
        saved = {name: getattr(self, name).copy() for name in STATE}
        events, self._events = self._events, None
        update(self, state, copy.deepcopy(rng))
        numpy_result = {name: getattr(self, name).copy() for name in STATE}
        for name in STATE:
            getattr(self, name)[:] = saved[name]
        self._events = events
        seen["compiled"] += self._compiled_update(state, copy.deepcopy(rng), *state.humans)
        for name in STATE:
            getattr(self, name)[:] = saved[name]
        update(self, state, rng)
        seen["updates"] += 1
        for name in STATE:
            seen["differences"] += numpy_result[name].tobytes() != getattr(self, name).tobytes()

    monkeypatch.setattr(behavior.GoalSeekingBehavior, "update", both)
    return seen


@pytest.mark.parametrize(
    ("scenario", "humans"), [("circle_crossing", 6), ("square_crossing", 10), ("corridor", 12)]
)
def test_compiled_update_equals_numpy_over_many_crossings(monkeypatch, scenario, humans):
    seen = _paired_updates(monkeypatch)
    sim = CrowdSimulation({"scenario": scenario, "num_humans": humans})
    rng = np.random.default_rng(5)
    for _ in range(3):
        sim.reset(rng)
        for _step in range(150):
            sim.step(np.array([[0.3, 0.1]]))
    assert seen["updates"] >= 450
    assert seen["differences"] == 0
    # most steps are decided by the kernel, including those with arrivals and departures
    assert seen["compiled"] > 0.8 * seen["updates"]


def test_same_trajectories_with_and_without_the_kernel(monkeypatch):
    def rollout() -> np.ndarray:
        sim = CrowdSimulation({"num_humans": 5})
        sim.reset(np.random.default_rng(11))
        frames = []
        for _ in range(200):
            sim.step(np.array([[0.2, 0.5]]))
            frames.append(np.concatenate([sim.humans.positions.ravel(), sim.humans.present]))
        return np.array(frames)

    compiled = rollout()
    monkeypatch.setattr(behavior, "load_events_kernel", lambda: None)
    assert not np.array_equal(compiled[0], compiled[-1])
    np.testing.assert_array_equal(rollout(), compiled)


def _call(kernel, goals, positions, present, passing, *, time=10.0, left_at=None, region=None):
    n = len(goals)
    listed, count = np.zeros(n, dtype=np.int64), np.zeros(1, dtype=np.int64)
    left = np.zeros(n) if left_at is None else np.asarray(left_at, dtype=np.float64)
    arrays = dict(
        goals=np.asarray(goals, np.complex128),
        present=np.asarray(present, bool),
        passing=np.asarray(passing, bool),
        left_at=left,
        speeds=np.ones(n),
    )
    region = np.array([1.0, 5.0, np.inf, np.inf]) if region is None else region
    answer = kernel(
        arrays["goals"], np.asarray(positions, np.complex128), arrays["present"],
        arrays["passing"], arrays["left_at"], arrays["speeds"], np.full(n, 100.0 + 0j),
        np.array([time, 0.3, 0.4 - 1e-9]), True, region, listed, count,
    )  # fmt: skip
    return answer, listed[: count[0]].tolist(), arrays


def test_kernel_leaves_threshold_cases_to_numpy():
    kernel = load_events_kernel()
    # exactly on the goal tolerance (to within the slack): numpy decides
    answer, _, _ = _call(kernel, [0.3 + 0j], [0j], [True], [False])
    assert answer == NOT_HANDLED
    # clearly inside: listed as an arrival, nothing changed yet
    answer, listed, arrays = _call(kernel, [0.1 + 0j], [0j], [True], [False])
    assert (answer, listed) == (ARRIVALS, [0])
    assert not arrays["passing"][0]
    # a passing pedestrian on the exit circle (to within the slack): numpy decides
    on_circle = 5.0 * (1 + SLACK / 4)
    answer, _, _ = _call(kernel, [99 + 0j], [on_circle + 0j], [True], [True])
    assert answer == NOT_HANDLED
    # clearly outside: parked, gone, not yet due back
    answer, listed, arrays = _call(kernel, [99 + 0j], [5.1 + 0j], [True], [True])
    assert (answer, listed) == (DONE, [])
    assert not arrays["present"][0] and not arrays["passing"][0]
    assert arrays["goals"][0] == 100.0 and arrays["speeds"][0] == 0.0
    assert arrays["left_at"][0] == 10.0
    # away for a frame period: due back, in ascending order
    answer, listed, _ = _call(
        kernel, [9j, 9j, 9j], [0j, 0j, 0j], [False, True, False], [False] * 3,
        left_at=[9.6, 0.0, 9.5],
    )  # fmt: skip
    assert (answer, listed) == (DONE, [0, 2])
    # an unknown exit test with someone passing: numpy decides
    answer, _, _ = _call(kernel, [99 + 0j], [0j], [True], [True], region=np.zeros(4))
    assert answer == NOT_HANDLED


def test_exit_region_only_where_the_class_defines_the_exit_test():
    class Wider(CircleCrossingScenario):
        name = "wider_circle_for_test"

        def outside(self, positions: np.ndarray) -> np.ndarray:
            return np.asarray(np.abs(positions) > 100.0)

    scenario = make_scenario("circle_crossing")
    region = compiled_exit_region(scenario)
    layout = scenario.config.layout
    assert region.tolist() == [1.0, layout.circle_radius + layout.exit_margin, np.inf, np.inf]
    assert compiled_exit_region(Wider(scenario.config)).tolist() == [0.0] * 4


def test_a_behaviour_with_its_own_kinematic_test_is_asked_every_step():
    class Stiff(behavior.SocialForceBehavior):
        name = "stiff_for_test"

        def kinematic(self) -> np.ndarray:
            return np.ones(self.num_humans, dtype=bool)

    assert not behavior.SocialForceBehavior.may_become_kinematic
    assert Stiff.may_become_kinematic
