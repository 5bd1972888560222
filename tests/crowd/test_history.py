"""Episodes start with a past: the recording's frames in replay, a burn-in in simulated scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crowdnav_geo.crowd.simulation as simulation_module
from crowdnav_geo.crowd import CrowdSimulation
from crowdnav_geo.crowd.layout import ScenarioLayout
from crowdnav_geo.crowd.replay import load_tracks
from crowdnav_geo.data import read_trajectories, recording_path
from crowdnav_geo.errors import ConfigError, SimulationError

SIMULATED = ["circle_crossing", "square_crossing", "corridor", "doorway"]


def _episode(sim: CrowdSimulation, seed: int, steps: int = 5) -> list[np.ndarray]:
    sim.reset(np.random.default_rng(seed))
    out = [*sim.history.last(sim.config.history_frames), sim.robots.positions]
    for _ in range(steps):
        sim.step(np.full((sim.num_robots, 2), 0.5))
        out += [sim.humans.positions, sim.humans.velocities, sim.robots.positions]
    return out


def test_replay_starts_with_the_recorded_frames_before_it(data_root):
    raw = read_trajectories(recording_path("crowds_zara01", "all_data", data_root))
    tracks = load_tracks("crowds_zara01", data_root)
    start = float(tracks.times[200])
    sim = CrowdSimulation({"scenario": "replay_zara1", "replay": {"start_time": start}})
    sim.reset(np.random.default_rng(0))
    assert sim.time == 0.0
    positions, present = sim.history.last(8)
    ped_ids = tracks.ped_ids[sim._behavior.columns]
    now = present[-1]
    assert now.sum() >= 3
    start_frame = round(start / 0.04)
    checked = 0
    for k in range(8):  # history frame k was recorded (7 - k) x 0.4 s before the start
        rows = np.flatnonzero(raw.frames == start_frame - 10 * (7 - k))
        for row in rows:
            slot = np.flatnonzero(ped_ids == raw.peds[row])
            if len(slot) == 0:  # left before the start: not in the episode
                continue
            assert present[k, slot[0]]
            np.testing.assert_allclose(positions[k, slot[0]], raw.xy[row], atol=1e-9)
            checked += 1
    assert checked >= 8 * 3
    # a pedestrian present at the start is present in every frame since its first recorded one
    first = tracks.first_times[sim._behavior.columns]
    recorded_frames = np.clip(np.round((start - first) / 0.4).astype(int) + 1, 0, 8)
    assert present[:, now].sum(axis=0).tolist() == recorded_frames[now].tolist()
    assert (recorded_frames[now] == 8).sum() >= 2
    assert not present[:, ~now].any()  # who enters later has no past yet


def test_replay_from_the_first_frame_has_no_past(data_root):
    tracks = load_tracks("crowds_zara01", data_root)
    config = {"scenario": "replay_zara1", "replay": {"start_time": float(tracks.times[0])}}
    sim = CrowdSimulation(config)
    sim.reset(np.random.default_rng(0))
    _, present = sim.history.last(8)
    assert not present[:-1].any() and present[-1].any()


@pytest.mark.parametrize("scenario", SIMULATED)
@pytest.mark.parametrize("behavior", ["social_force", "orca"])
def test_burn_in_gives_walked_histories_and_restarts_the_time(scenario, behavior):
    sim = CrowdSimulation({"scenario": scenario, "num_humans": 8, "behavior": behavior})
    sim.reset(np.random.default_rng(3))
    assert sim.time == 0.0
    positions, present = sim.history.last(8)
    walked = present.all(axis=0)  # all 8 frames (open scenes: some may have left and re-entered)
    assert walked.mean() >= 0.75
    steps = np.linalg.norm(np.diff(positions[:, walked], axis=0), axis=-1)  # [7, H'] m per 0.4 s
    assert np.median(steps) > 0.15  # walking (0.2-0.5 m per frame), not a standing start
    assert np.median(np.linalg.norm(sim.humans.velocities[walked], axis=1)) > 0.3
    np.testing.assert_allclose(sim.robots.positions, sim.layout.robot_starts)
    np.testing.assert_array_equal(sim.robots.velocities, 0.0)
    gaps = np.linalg.norm(sim.humans.positions[:, None] - sim.robots.positions[None], axis=-1)
    cfg = sim.config
    assert gaps.min() >= cfg.robot_radius + cfg.human_radius + cfg.spawn_clearance
    sim.step(np.zeros((1, 2)))
    assert sim.time == pytest.approx(cfg.dt)


def _crossing(robot_start: tuple[float, float]) -> ScenarioLayout:
    """One pedestrian walking along y = 0 through ``robot_start`` during the burn-in."""
    return ScenarioLayout(
        human_starts=np.array([[-3.0, 0.0]]),
        human_goals=np.array([[8.0, 0.0]]),
        robot_starts=np.array([robot_start]),
        robot_goals=np.array([[0.5, 3.0]]),
        desired_speeds=np.array([1.2]),
    )


def _burnt_in(robot_start: tuple[float, float], visible: bool = True) -> CrowdSimulation:
    sim = CrowdSimulation({"robot_visible": visible, "history_frames": 20})
    sim.reset(np.random.default_rng(0), layout=_crossing(robot_start))
    return sim


def test_pedestrians_walk_through_the_absent_robot_during_burn_in():
    sim = _burnt_in((0.5, 0.05))
    positions, present = sim.history.last(20)
    walked = positions[present][:, 0]
    assert walked.min() < 0.0 < 0.5 < walked.max()  # it crossed the robot's start
    on_path = np.abs(positions[present][:, 1]).max()
    assert on_path < 1e-6  # and never swerved: the robot was not there to avoid
    assert np.linalg.norm(sim.humans.positions[0] - sim.robots.positions[0]) >= 0.7
    collisions = sim.step(np.zeros((1, 2)))
    assert not collisions  # nothing from the burn-in is reported
    # the same walk whether the robot is elsewhere (no wait for its start) or invisible: it was
    # absent. Histories are compared from the first frame, over the frames both recorded.
    elsewhere = _burnt_in((0.5, -2.5))
    invisible = _burnt_in((0.5, 0.05), visible=False)
    mine = sim.history.last(sim.history.frames_appended)[0]
    assert elsewhere.history.frames_appended == 9 < len(mine)  # 3.2 s: frames 0, 0.4, ..., 3.2
    for other in (elsewhere, invisible):
        theirs = other.history.last(other.history.frames_appended)[0]
        frames = min(len(theirs), len(mine))
        np.testing.assert_array_equal(theirs[:frames], mine[:frames])


def test_burn_in_waits_until_the_robot_start_is_clear():
    sim = _burnt_in((0.5, 0.05))
    # 3.2 s would leave the pedestrian on the robot's start; the burn-in went on until it was clear
    assert sim.humans.positions[0, 0] > 0.5 + 0.7 - 0.05
    assert sim.history.frames_appended > 9


def test_a_start_that_stays_occupied_is_an_error_or_a_new_layout(monkeypatch):
    blocked = _crossing((0.5, 0.05))
    blocked.human_goals = np.array([[0.5, 0.05]])  # it walks to the robot's start and stays
    sim = CrowdSimulation({"new_goal_on_arrival": False})
    with pytest.raises(SimulationError, match="still occupied"):
        sim.reset(np.random.default_rng(0), layout=blocked)
    # a drawn layout is drawn again (no extension here: the first blocked start redraws)
    monkeypatch.setattr(simulation_module, "BURN_IN_EXTENSION_S", 0.0)
    sim = CrowdSimulation({"scenario": "square_crossing", "num_humans": 20})
    generate = sim.scenario.generate
    draws: list[int] = []
    monkeypatch.setattr(sim.scenario, "generate", lambda *a: draws.append(1) or generate(*a))
    redrawn = []
    for seed in range(30):
        draws.clear()
        sim.reset(np.random.default_rng(seed))
        if len(draws) > 1:
            redrawn.append(seed)
            present = sim.humans.present
            gaps = np.linalg.norm(sim.humans.positions[present] - sim.robots.positions[0], axis=1)
            assert gaps.min() >= 0.7
            first = sim.humans.positions.copy()
            sim.reset(np.random.default_rng(seed))  # the same seed draws the same layouts
            np.testing.assert_array_equal(sim.humans.positions, first)
    assert redrawn  # square crossing at 20 humans blocks about a third of the starts


def test_no_burn_in_keeps_the_cold_start():
    sim = CrowdSimulation({"num_humans": 6, "burn_in": 0.0})
    sim.reset(np.random.default_rng(0))
    np.testing.assert_array_equal(sim.humans.positions, sim.layout.human_starts)
    np.testing.assert_array_equal(sim.humans.velocities, 0.0)
    _, present = sim.history.last(8)
    assert present[-1].all() and not present[:-1].any()
    assert sim.history.frames_appended == 1


@pytest.mark.parametrize("scenario", SIMULATED)
@pytest.mark.parametrize("behavior", ["social_force", "orca"])
def test_same_seed_same_episode_after_burn_in(scenario, behavior):
    config = {"scenario": scenario, "num_humans": 10, "behavior": behavior}
    first, second = CrowdSimulation(config), CrowdSimulation(config)
    for a, b in zip(_episode(first, 7), _episode(second, 7), strict=True):
        np.testing.assert_array_equal(a, b)
    other = _episode(CrowdSimulation(config), 8)
    assert not np.array_equal(other[0], _episode(first, 7)[0])


@pytest.mark.parametrize("value", [-0.4, math.nan, math.inf])
def test_bad_burn_in_names_the_key(value):
    with pytest.raises(ConfigError, match="burn_in"):
        CrowdSimulation({"burn_in": value})
