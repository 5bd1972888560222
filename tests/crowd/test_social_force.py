"""Social force that moves like people: anticipation, turn-rate limit, walking through goals."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from crowdnav_geo.crowd import CrowdSimulation, ScenarioLayout, SocialForceConfig, SocialForceModel
from crowdnav_geo.crowd.social_force import limit_turn

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from sim_realism import crowd_statistics

HM95 = {"pedestrian_strength": 2.1, "anticipation_strength": 0.0, "max_turn_rate": 0.0}


def _model(backend: str, **overrides) -> SocialForceModel:
    model = SocialForceModel(SocialForceConfig(backend=backend, **overrides), np.zeros((0, 2, 2)))
    model.set_pairs(np.array([[False, True], [True, False]]))
    return model


def _head_on(backend: str, **overrides) -> np.ndarray:
    """Velocities after 0.1 s of two walkers 6 m apart, meeting head-on 0.2 m off-centre."""
    positions = np.array([-3.0 + 0j, 3.0 + 0.2j])
    velocities = np.array([1.3 + 0j, -1.3 + 0j])
    targets = positions + 10 * velocities
    return _model(backend, **overrides).velocities_after(
        0.1, positions, velocities, targets, np.full(2, 1.3), np.full(2, 1.7),
        positions, velocities, np.ones(2),
    )  # fmt: skip


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_anticipation_sidesteps_a_collision_seconds_ahead(backend):
    with_anticipation = _head_on(backend)
    without = _head_on(backend, anticipation_strength=0.0)
    # 6 m apart the HM95 potential is negligible; the time to collision (2.2 s) is not
    np.testing.assert_allclose(without, [1.3, -1.3], atol=1e-6)
    assert with_anticipation[0].imag < -0.005 < 0.005 < with_anticipation[1].imag  # apart
    assert with_anticipation[0].real < without[0].real  # and a little braking


def test_numpy_and_numba_agree_with_anticipation_and_turn_limit():
    rng = np.random.default_rng(5)
    n = 9
    positions = rng.normal(size=n) * 1.5 + 1j * rng.normal(size=n) * 1.5
    velocities = rng.normal(size=n) * 0.8 + 1j * rng.normal(size=n) * 0.8
    targets = rng.normal(size=n) * 5 + 1j * rng.normal(size=n) * 5
    valid = ~np.eye(n, dtype=bool)
    results = {}
    for backend in ("numpy", "numba"):
        for name, overrides in {"full": {}, "plain": {"max_turn_rate": 0.0}}.items():
            model = SocialForceModel(
                SocialForceConfig(backend=backend, **overrides), np.zeros((0, 2, 2))
            )
            model.set_pairs(valid)
            results[backend, name] = model.velocities_after(
                0.4, positions, velocities, targets, np.full(n, 1.3), np.full(n, 1.7),
                positions, velocities, np.ones(n),
            )  # fmt: skip
    for name in ("full", "plain"):
        np.testing.assert_allclose(
            results["numpy", name], results["numba", name], rtol=1e-9, atol=1e-9
        )
    assert np.abs(results["numpy", "full"] - results["numpy", "plain"]).max() > 0.05  # it binds


def test_turn_limit_caps_the_change_across_the_heading_only():
    velocities = np.array([1.0 + 0j, 0.2 + 0j, 0j])
    targets = np.array([0 + 1j, -0.5 + 0j, 0 + 1j])
    limited = limit_turn(velocities, targets, max_turn=0.1)
    assert limited[0] == pytest.approx(0.0 + 0.1j)  # braking kept, sideways change capped
    assert limited[1] == pytest.approx(-0.5 + 0j)  # reversing by braking is not a turn
    assert limited[2] == targets[2]  # a standing pedestrian steps off in any direction
    # the slow walker's cap acts at TURN_MIN_SPEED (0.5 m/s)
    assert limit_turn(velocities[1:2], np.array([0.2 + 1j]), 0.1)[0] == pytest.approx(0.2 + 0.05j)


def _crossing(config: dict, steps: int = 40) -> tuple[np.ndarray, np.ndarray]:
    layout = ScenarioLayout(
        human_starts=np.array([[-3.0, 0.0]]),
        human_goals=np.array([[3.0, 0.0]]),
        desired_speeds=np.array([1.25]),
    )
    sim = CrowdSimulation({"num_robots": 0, "history_frames": steps + 1, **config})
    sim.reset(np.random.default_rng(0), num_robots=0, layout=layout)
    for _ in range(steps):
        sim.step(np.zeros((0, 2)))
    return sim.history.last(steps + 1)


@pytest.mark.parametrize("behavior", ["social_force", "orca"])
def test_arrivals_walk_through_leave_and_come_back_in(behavior):
    positions, present = _crossing({"behavior": behavior, "burn_in": 0.0})
    track = positions[:, 0]
    gone = np.flatnonzero(~present[:, 0])
    assert len(gone) >= 1  # away for at least one frame
    before = track[: gone[0], 0]
    assert before.max() > 5.5 and np.all(np.diff(before) > 0)  # through its goal and out: no turn
    back = np.flatnonzero(present[:, 0] & (np.arange(len(present)) > gone[-1]))
    assert len(back) >= 3
    entry = track[back[0]]
    assert 5.0 < np.hypot(*entry) <= 4.0 + 1.5  # entered 1.5 m outside the 4 m circle
    assert np.hypot(*track[back[-1]]) < np.hypot(*entry)  # walking in


def test_without_reentry_they_turn_round_and_closed_scenes_always_do():
    positions, present = _crossing({"reenter": False, "burn_in": 0.0})
    assert present.all()
    assert positions[:, 0, 0].max() < 3.6  # it turned at its goal
    sim = CrowdSimulation({"scenario": "doorway", "num_humans": 4})
    sim.reset(np.random.default_rng(0))
    for _ in range(60):
        sim.step(np.zeros((1, 2)))
        assert sim.humans.present.all()


def _turning(social_force: dict, seeds: range) -> tuple[float, int]:
    turns, contacts = [], 0
    for seed in seeds:
        sim = CrowdSimulation(
            {"num_humans": 20, "num_robots": 0, "history_frames": 101, "social_force": social_force}
        )
        sim.reset(np.random.default_rng(seed), num_robots=0)
        for _ in range(100):
            contacts += sum(c.kind == "human-human" for c in sim.step(np.zeros((0, 2))))
        turns.append(crowd_statistics(*sim.history.last(101))["turn_deg"])
    return float(np.concatenate(turns).mean()), contacts


def test_crowd_turns_and_jostles_far_less_than_hm95():
    ours, ours_contacts = _turning({}, range(2))
    hm95, hm95_contacts = _turning(HM95, range(2))
    assert ours < 10.0 < 20.0 < hm95  # deg per 0.4 s step; ETH/UCY: 4.2
    assert ours_contacts * 5 < hm95_contacts


@pytest.mark.parametrize("behavior", ["social_force", "orca"])
def test_reentries_are_deterministic_and_lookahead_does_not_disturb_them(behavior):
    def run(lookahead: bool, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
        sim = CrowdSimulation({"behavior": behavior, "num_humans": 8})
        sim.reset(np.random.default_rng(seed))
        frames, present = [], []
        for _ in range(50):
            if lookahead:
                sim.lookahead(12)
            sim.step(np.array([[0.3, 0.2]]))
            frames.append(sim.humans.positions)
            present.append(sim.humans.present)
        return np.array(frames), np.array(present)

    plain, present = run(False)
    assert (~present).any()  # someone left and came back in during the run
    for other in (run(False), run(True)):
        np.testing.assert_array_equal(other[0], plain)
        np.testing.assert_array_equal(other[1], present)
    assert not np.array_equal(run(False, seed=3)[0], plain)


@pytest.mark.parametrize("behavior", ["social_force", "orca"])
def test_lookahead_follows_exits_and_entries(behavior):
    layout = ScenarioLayout(
        human_starts=np.array([[-3.0, 0.0], [0.0, -3.0]]),
        human_goals=np.array([[3.0, 0.0], [0.0, 3.0]]),
        desired_speeds=np.array([1.25, 1.0]),
    )
    sim = CrowdSimulation({"behavior": behavior, "num_robots": 0, "burn_in": 0.0})
    sim.reset(np.random.default_rng(0), num_robots=0, layout=layout)
    for _ in range(12):
        sim.step(np.zeros((0, 2)))
    predicted = sim.lookahead(12)
    future, present = [], []
    for _ in range(12):
        sim.step(np.zeros((0, 2)))
        future.append(sim.humans.positions)
        present.append(sim.humans.present)
    present = np.array(present)
    assert (~present[:, 0]).any() and present[-1, 0]  # the first one left and came back in
    np.testing.assert_allclose(predicted, np.array(future), atol=1e-9)  # no contacts: exact


def test_slowdown_at_the_goal_is_the_same_in_numpy_and_numba():
    rng = np.random.default_rng(11)
    n = 8
    positions = rng.normal(size=n) * 2 + 1j * rng.normal(size=n) * 2
    velocities = rng.normal(size=n) * 0.5 + 1j * rng.normal(size=n) * 0.5
    # half of them within the 1 m slow-down distance of their goal, half far from it
    goals = positions + np.where(np.arange(n) < n // 2, 0.4, 4.0) * np.exp(
        1j * rng.uniform(0, 6, n)
    )
    results = {}
    for backend in ("numpy", "numba"):
        model = SocialForceModel(SocialForceConfig(backend=backend), np.zeros((0, 2, 2)))
        model.set_pairs(~np.eye(n, dtype=bool))
        for slow in (0.0, 1.0):
            results[backend, slow] = model.velocities_after(
                0.1, positions, velocities, goals, np.full(n, 1.3), np.full(n, 1.7),
                positions, velocities, np.ones(n), goals=goals, slowdown_distance=slow,
            )  # fmt: skip
    for slow in (0.0, 1.0):
        np.testing.assert_allclose(results["numpy", slow], results["numba", slow], atol=1e-12)
    near = np.arange(n) < n // 2
    change = np.abs(results["numpy", 1.0] - results["numpy", 0.0])
    assert change[near].min() > 1e-3  # those near the goal want less speed
    assert change[~near].max() == 0.0  # the others are untouched
