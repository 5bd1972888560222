from __future__ import annotations

import numpy as np
import pytest

from crowdnav_geo.crowd import CrowdSimulation
from crowdnav_geo.crowd.replay import load_tracks, tracks_from_trajectories
from crowdnav_geo.data import read_trajectories, recording_path
from crowdnav_geo.errors import DatasetNotFoundError


def _xy(values: np.ndarray) -> np.ndarray:
    return np.column_stack([values.real, values.imag])


def test_tracks_interpolate_inside_gaps_and_between_frames():
    frames = np.array([0, 10, 30, 10, 20])
    peds = np.array([1, 1, 1, 2, 2])
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [5.0, 5.0], [5.0, 6.0]])
    tracks = tracks_from_trajectories("toy", frames, peds, xy)
    np.testing.assert_allclose(tracks.times, [0.0, 0.4, 0.8, 1.2])
    assert tracks.present.tolist() == [[True, False], [True, True], [True, True], [True, False]]
    positions, present = tracks.at(0.6, np.array([0, 1]))  # halfway between frames 10 and 20
    np.testing.assert_allclose(_xy(positions), [[1.5, 0.0], [5.0, 5.5]])
    assert present.tolist() == [True, True]
    positions, present = tracks.at(1.0, np.array([0, 1]))
    assert present.tolist() == [True, False]


def test_replay_follows_the_recording_and_enters_and_leaves(data_root):
    sim = CrowdSimulation({"scenario": "replay_zara1", "replay": {"start_time": 20.0}})
    sim.reset(np.random.default_rng(0))
    tracks = load_tracks("crowds_zara01", data_root)
    columns = sim._behavior.columns
    seen_enter = seen_leave = False
    previous = sim.humans.present.copy()
    for _ in range(60):
        sim.step(np.zeros((1, 2)))
        recorded, present = tracks.at(20.0 + sim.time, columns)
        humans = sim.humans
        assert humans.present.tolist() == present.tolist()
        np.testing.assert_allclose(humans.positions[present], _xy(recorded[present]), atol=1e-9)
        assert (humans.positions[~present, 0] >= 1e4).all()  # parked out of the way
        seen_enter |= bool((humans.present & ~previous).any())
        seen_leave |= bool((~humans.present & previous).any())
        previous = humans.present.copy()
    assert seen_enter and seen_leave


def test_replay_rows_match_the_raw_file_at_recorded_frames(data_root):
    raw = read_trajectories(recording_path("biwi_hotel", "all_data", data_root))
    tracks = load_tracks("biwi_hotel", data_root)
    rows = np.flatnonzero(raw.frames == raw.frames[500])
    columns = np.searchsorted(tracks.ped_ids, raw.peds[rows])
    positions, present = tracks.at(float(raw.frames[500]) * 0.04, columns)
    assert present.all()
    np.testing.assert_allclose(_xy(positions), raw.xy[rows])


def test_reactive_replay_avoids_the_robot_and_rejoins(data_root):
    sim = CrowdSimulation(
        {"scenario": "replay_zara1", "replay": {"start_time": 20.0, "reactive": True}}
    )
    sim.reset(np.random.default_rng(0))
    behavior = sim._behavior
    tracks, columns = behavior.tracks, behavior.columns
    # Put the robot right on the path of a pedestrian present now, then drive it away.
    now, present_now = tracks.at(20.0, columns)
    ahead, present_ahead = tracks.at(20.0 + 2.4, columns)
    moved = np.where(present_now & present_ahead, np.abs(ahead - now), 0.0)
    target = int(np.argmax(moved))
    assert moved[target] > 1.5
    future = ahead[[target]]
    layout = sim.layout
    layout.robot_starts = _xy(future)
    layout.robot_goals = layout.robot_starts + 1.0
    sim.reset(np.random.default_rng(0), layout=layout)
    reacted = rejoined = False
    for step in range(60):
        command = np.zeros((1, 2)) if step < 8 else np.array([[0.0, 2.0]])
        sim.step(command)
        reacting = sim._behavior.reacting[target]
        reacted |= bool(reacting)
        if reacted and not reacting and sim.humans.present[target]:
            recorded, _ = tracks.at(20.0 + sim.time, columns[[target]])
            np.testing.assert_allclose(sim.humans.positions[target], _xy(recorded)[0], atol=1e-9)
            rejoined = True
            break
    assert reacted and rejoined


def test_replay_missing_recording(tmp_path):
    sim = CrowdSimulation({"scenario": "replay_eth", "replay": {"data_root": str(tmp_path)}})
    with pytest.raises(DatasetNotFoundError, match=r"biwi_eth\.txt not found"):
        sim.reset(np.random.default_rng(0))


def test_replay_is_deterministic(data_root):
    runs = []
    for _ in range(2):
        sim = CrowdSimulation({"scenario": "replay_univ", "replay": {"reactive": True}})
        sim.reset(np.random.default_rng(5))
        trail = []
        for _ in range(20):
            sim.step(np.array([[0.5, 0.2]]))
            trail.append(np.concatenate([sim.humans.positions, sim.robots.positions]))
        runs.append(np.array(trail))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_replay_lookahead_is_the_recording(data_root):
    sim = CrowdSimulation({"scenario": "replay_hotel", "replay": {"start_time": 60.0}})
    sim.reset(np.random.default_rng(0))
    sim.step(np.zeros((1, 2)))
    predicted = sim.lookahead(12)
    for k in range(12):
        sim.step(np.zeros((1, 2)))
        present = sim.humans.present
        np.testing.assert_allclose(predicted[k][present], sim.humans.positions[present], atol=1e-9)


def test_reset_between_windows_of_different_size(data_root):
    sim = CrowdSimulation({"scenario": "replay_zara1", "replay": {"window": 30.0}})
    sizes = set()
    for seed in range(4):
        sim.reset(np.random.default_rng(seed))
        sizes.add(len(sim.humans.present))
        for _ in range(3):
            sim.step(np.zeros((1, 2)))
        assert sim.humans.present.shape == sim.humans.positions.shape[:1]
    assert len(sizes) > 1
