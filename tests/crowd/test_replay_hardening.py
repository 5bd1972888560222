"""Replay edge cases: pedestrians entering next to a reacting one, robot spawns, pickling."""

from __future__ import annotations

import numpy as np

from crowdnav_geo.crowd import CrowdSimulation
from crowdnav_geo.sim.world import MAX_BODY_SPEED_MS


def _random_walk(sim: CrowdSimulation, seed: int, steps: int) -> tuple[float, float]:
    """Largest one-step jump [m] of a present pedestrian and largest human speed [m/s]."""
    rng = np.random.default_rng(seed + 10**6)
    jump = speed = 0.0
    before = sim.humans
    for _ in range(steps):
        action = rng.uniform(-1, 1, size=(1, 2))
        action /= max(1.0, float(np.linalg.norm(action)))
        sim.step(action)
        now = sim.humans
        both = now.present & before.present
        if both.any():
            moved = np.linalg.norm(now.positions - before.positions, axis=1)[both]
            jump = max(jump, float(moved.max()))
            speed = max(speed, float(np.linalg.norm(now.velocities, axis=1)[now.present].max()))
        before = now
    return jump, speed


def test_a_pedestrian_entering_beside_a_reacting_one_does_not_throw_it(data_root):
    # Seed 319 on zara2: pedestrian 8 enters at t = 0.8 s touching pedestrian 7, who reacts to the
    # robot. It used to walk in from its parking place at 1e5 m/s and throw pedestrian 7 1.3 km.
    sim = CrowdSimulation({"scenario": "replay_zara2", "replay": {"reactive": True}})
    sim.reset(np.random.default_rng(319), num_robots=1)
    jump, speed = _random_walk(sim, 319, 20)
    assert jump < 2.0  # [m] in 0.4 s
    assert speed <= MAX_BODY_SPEED_MS


def test_reactive_replay_random_walks_stay_bounded(data_root):
    scenes = ["replay_zara1", "replay_eth", "replay_hotel", "replay_univ", "replay_zara2"]
    for seed in (66, 91, 99, 151, 227):  # each teleported a pedestrian before
        sim = CrowdSimulation({"scenario": scenes[seed % 5], "replay": {"reactive": True}})
        sim.reset(np.random.default_rng(seed), num_robots=1)
        jump, speed = _random_walk(sim, seed, 50)
        assert jump < 5.0, seed  # eth records people walking up to 6.5 m/s
        assert speed <= MAX_BODY_SPEED_MS, seed


def test_no_first_step_can_touch_a_recorded_pedestrian(data_root):
    # CrowdGeo-Replay-v0 (zara1) collided at step 1 whatever the robot did on 4 of 100 seeds
    # (41, 80 and 92 among them). Now every recorded position of the first step (and one frame
    # more) is farther from the start than the two radii plus a full 1 m/s step.
    for seed in range(100):
        sim = CrowdSimulation({"scenario": "replay_zara1"})
        sim.reset(np.random.default_rng(seed), num_robots=1)
        behavior, cfg = sim._behavior, sim.config
        robot = complex(*sim.robots.positions[0])
        for offset in np.arange(0.0, 0.8 + 1e-9, 0.05):
            positions, present = behavior.tracks.at(behavior.start_time + offset, behavior.columns)
            gaps = np.abs(positions[present] - robot) - cfg.robot_radius - cfg.human_radius
            assert (gaps >= 0.4 * 1.0).all(), (seed, offset, gaps.min())
        collisions = sim.step(np.zeros((1, 2)))
        assert not [c for c in collisions if c.kind == "robot-human"], seed
