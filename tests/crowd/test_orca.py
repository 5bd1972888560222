"""ORCA pedestrians (behaviour "orca", RVO2 through pyrvo) driving pymunk bodies."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo.envs  # noqa: F401  (registers the Gym ids)
from crowdnav_geo.crowd import CrowdConfig, CrowdSimulation, OrcaBehavior, ScenarioLayout
from crowdnav_geo.crowd.orca import counter_clockwise, require_pyrvo, wall_rectangles
from crowdnav_geo.errors import ConfigError, MissingDependencyError

ORCA = {"behavior": "orca"}
NO_BURN_IN = {"behavior": "orca", "burn_in": 0.0}  # episodes start at the layout


def _rollout(config: dict, seed: int, steps: int = 40, lookahead: bool = False) -> np.ndarray:
    sim = CrowdSimulation({**ORCA, **config})
    sim.reset(np.random.default_rng(seed))
    frames = []
    for _ in range(steps):
        if lookahead:
            sim.lookahead(12)
        sim.step(np.array([[0.4, 0.3]]))
        frames.append(np.concatenate([sim.humans.positions, sim.robots.positions]))
    return np.array(frames)


def test_orca_is_selected_by_the_crowd_config():
    sim = CrowdSimulation(ORCA)
    sim.reset(np.random.default_rng(0))
    assert isinstance(sim._behavior, OrcaBehavior)
    assert CrowdConfig().behavior == "social_force"


def test_unknown_or_replay_behaviour_is_a_config_error():
    with pytest.raises(ConfigError, match="orca"):
        CrowdConfig(behavior="orcca")
    with pytest.raises(ConfigError, match="'replay'"):
        CrowdConfig(behavior="replay")  # it cannot drive a simulated scene


def test_bad_orca_constants_are_config_errors():
    with pytest.raises(ConfigError, match="time_horizon"):
        CrowdSimulation({"orca": {"time_horizon": 0.0}})
    with pytest.raises(ConfigError, match="v_pref_spread"):
        CrowdSimulation({"orca": {"v_pref": 1.0, "v_pref_spread": 1.0}})
    with pytest.raises(ConfigError, match="goal_change_chance"):
        CrowdSimulation({"orca": {"goal_change_chance": 1.5}})


def test_circle_crossing_pedestrians_reach_their_goals():
    sim = CrowdSimulation({**NO_BURN_IN, "num_humans": 10, "new_goal_on_arrival": False})
    sim.reset(np.random.default_rng(0), num_robots=0)
    goals = sim.humans.goals.copy()
    np.testing.assert_allclose(goals, -sim.humans.positions)  # CrowdNav: the opposite point
    for _ in range(75):  # 30 s for a walk of about 8 m at 1 m/s
        sim.step(np.zeros((0, 2)))
    missed = np.linalg.norm(sim.humans.positions - goals, axis=1)
    assert missed.max() < 0.35
    assert np.linalg.norm(sim.humans.velocities, axis=1).max() < 0.05  # they stand there


def test_speeds_stay_at_or_below_v_pref():
    sim = CrowdSimulation({**ORCA, "num_humans": 10, "orca": {"v_pref": 0.8}})
    sim.reset(np.random.default_rng(1), num_robots=0)
    fastest = 0.0
    for _ in range(40):
        sim.step(np.zeros((0, 2)))
        fastest = max(fastest, np.linalg.norm(sim.humans.velocities, axis=1).max())
    assert 0.7 < fastest <= 0.8 + 1e-3


def _human_contacts(config: dict, seeds: range, steps: int = 60) -> int:
    count = 0
    for seed in seeds:
        sim = CrowdSimulation(config)
        sim.reset(np.random.default_rng(seed), num_robots=0)
        for _ in range(steps):
            count += sum(c.kind == "human-human" for c in sim.step(np.zeros((0, 2))))
    return count


def test_pedestrians_avoid_each_other():
    crowd = {"num_humans": 10}
    orca = _human_contacts({**crowd, **ORCA}, range(3))
    # ORCA keeps 10 people crossing one circle almost free of contacts; HM95's social force
    # (without anticipation) does not
    assert orca <= 3
    hm95 = {"pedestrian_strength": 2.1, "anticipation_strength": 0.0, "max_turn_rate": 0.0}
    assert orca < _human_contacts({**crowd, "social_force": hm95}, range(3))


def _robot_through_crowd(visible: bool) -> tuple[float, int, np.ndarray]:
    """Closest approach [m], robot-human contacts and the humans' paths ``[T, 2, 2]`` m."""
    layout = ScenarioLayout(
        human_starts=np.array([[-3.0, 0.0], [-3.0, 1.0]]),
        human_goals=np.array([[4.0, 0.0], [4.0, 1.0]]),
        robot_starts=np.array([[3.0, 0.05]]),
        robot_goals=np.array([[-3.0, 0.05]]),
    )
    sim = CrowdSimulation({**ORCA, "robot_visible": visible, "new_goal_on_arrival": False})
    sim.reset(np.random.default_rng(0), layout=layout)
    closest, hits, paths = np.inf, 0, []
    for _ in range(15):
        collisions = sim.step(np.array([[-1.0, 0.0]]))
        hits += sum(c.kind == "robot-human" for c in collisions)
        gaps = np.linalg.norm(sim.humans.positions - sim.robots.positions[0], axis=1)
        closest = min(closest, gaps.min())
        paths.append(sim.humans.positions)
    return closest, hits, np.array(paths)


def test_visible_robot_is_avoided_invisible_one_is_walked_into():
    closest_visible, hits_visible, paths_visible = _robot_through_crowd(True)
    closest_invisible, hits_invisible, paths_invisible = _robot_through_crowd(False)
    assert hits_visible == 0 and closest_visible > 0.6
    assert hits_invisible >= 1 and closest_invisible < closest_visible
    # seen, the robot makes them swerve before any contact
    assert np.abs(paths_visible[:5] - paths_invisible[:5]).max() > 0.1


def test_same_seed_same_trajectories_and_lookahead_does_not_disturb():
    config = {"num_humans": 8, "orca": {"random_goal_changes": True}}
    plain = _rollout(config, seed=3, steps=30)
    np.testing.assert_array_equal(plain, _rollout(config, seed=3, steps=30))
    np.testing.assert_array_equal(plain, _rollout(config, seed=3, steps=30, lookahead=True))
    assert not np.array_equal(plain, _rollout(config, seed=4, steps=30))


def test_lookahead_matches_future_without_contacts():
    layout = ScenarioLayout(
        human_starts=np.array([[-4.0, -3.0], [4.0, 3.0], [-4.0, 3.5]]),
        human_goals=np.array([[4.0, -3.0], [-4.0, 3.0], [4.0, 2.5]]),
        robot_starts=np.array([[0.0, 0.0]]),
        robot_goals=np.array([[0.0, 1.0]]),
    )
    sim = CrowdSimulation({**ORCA, "new_goal_on_arrival": True})
    sim.reset(np.random.default_rng(0), layout=layout)
    sim.step(np.array([[0.0, 0.1]]))
    predicted = sim.lookahead(12)
    future = []
    for _ in range(12):
        sim.step(np.array([[0.0, 0.1]]))
        future.append(sim.humans.positions)
    # pymunk integrates the same forces; RVO2 computes in single precision
    np.testing.assert_allclose(predicted, np.array(future), atol=1e-4)


def test_random_goal_changes_follow_crowdnav_plus_plus():
    config = {**NO_BURN_IN, "num_humans": 10, "orca": {"random_goal_changes": True}}
    sim = CrowdSimulation(config)
    sim.reset(np.random.default_rng(2), num_robots=0)
    before = sim.humans.goals.copy()
    for _ in range(12):  # up to t = 4.8 s: no change time yet
        sim.step(np.zeros((0, 2)))
    np.testing.assert_array_equal(sim.humans.goals, before)
    sim.step(np.zeros((0, 2)))
    sim.step(np.zeros((0, 2)))  # the step starting at t = 5.2 s sees the 5 s change time
    changed = np.any(sim.humans.goals != before, axis=1)
    assert 1 <= changed.sum() <= 9  # chance 0.5 each
    radius = np.linalg.norm(sim.humans.goals[changed], axis=1)
    assert np.all(np.abs(radius - 4.0) < 0.75)  # on the circle, with spawn noise


@pytest.mark.parametrize("scenario", ["corridor", "doorway"])
def test_walls_are_rvo2_obstacles(scenario):
    sim = CrowdSimulation({**ORCA, "scenario": scenario, "num_humans": 8})
    sim.reset(np.random.default_rng(0))
    start_side = np.sign(sim.humans.positions[:, 0])
    wall_hits = 0
    for _ in range(100):
        wall_hits += sum(c.kind == "human-wall" for c in sim.step(np.zeros((1, 2))))
    positions = sim.humans.positions
    if scenario == "corridor":
        between = np.abs(positions[:, 0]) <= 8.0  # walkers leave and enter at the open ends
        assert np.abs(positions[between, 1]).max() < 2.0
    else:
        assert (np.sign(positions[:, 0]) != start_side).sum() >= 4  # through the door
        assert np.abs(positions).max() < 6.5
    assert wall_hits <= 2


def test_obstacle_geometry_helpers():
    rect = wall_rectangles(np.array([[[0.0, 0.0], [2.0, 0.0]]]), half_width=0.1)[0]
    np.testing.assert_allclose(rect, [[-0.1, -0.1], [2.1, -0.1], [2.1, 0.1], [-0.1, 0.1]])
    square = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]])  # clockwise
    np.testing.assert_array_equal(counter_clockwise(square), square[::-1])
    np.testing.assert_array_equal(counter_clockwise(square[::-1]), square[::-1])


def test_missing_pyrvo_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrvo", None)  # makes "import pyrvo" fail
    with pytest.raises(MissingDependencyError, match=r"crowdnav-geo\[orca\]") as error:
        require_pyrvo()
    assert isinstance(error.value, ImportError)
    sim = CrowdSimulation(ORCA)
    with pytest.raises(ImportError, match=r"pip install \"crowdnav-geo\[orca\]\""):
        sim.reset(np.random.default_rng(0))


def test_gym_env_runs_orca_pedestrians():
    config = {"num_humans": 6, "crowd": ORCA, "forecast": {"name": "constant_velocity"}}
    env = gym.make("CrowdGeo-v0", config=config)
    try:
        env.reset(seed=0)
        assert isinstance(env.unwrapped.sim._behavior, OrcaBehavior)
        for _ in range(5):
            env.step(env.action_space.sample())
    finally:
        env.close()
