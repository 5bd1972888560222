from __future__ import annotations

import numpy as np
import pytest

from crowdnav_geo.crowd import (
    CrowdConfig,
    CrowdSimulation,
    ScenarioLayout,
    SocialForceConfig,
    SocialForceModel,
    available_scenarios,
    make_scenario,
)
from crowdnav_geo.crowd.layout import wall_clearance
from crowdnav_geo.errors import ConfigError, SimulationError

SOCIAL_SCENARIOS = ["circle_crossing", "square_crossing", "corridor", "doorway"]


def _rollout(config: dict, seed: int, steps: int = 40, num_robots: int = 1) -> np.ndarray:
    sim = CrowdSimulation(config)
    sim.reset(np.random.default_rng(seed), num_robots=num_robots)
    command = np.tile([[0.4, 0.3]], (num_robots, 1))
    frames = []
    for _ in range(steps):
        sim.step(command)
        frames.append(np.concatenate([sim.humans.positions, sim.robots.positions]))
    return np.array(frames)


@pytest.mark.parametrize("scenario", SOCIAL_SCENARIOS)
def test_same_seed_gives_bit_identical_trajectories(scenario):
    config = {"scenario": scenario, "num_humans": 8}
    a, b = _rollout(config, seed=7), _rollout(config, seed=7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, _rollout(config, seed=8))


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_determinism_per_backend_and_lookahead_does_not_disturb(backend):
    config = {"num_humans": 6, "social_force": {"backend": backend}}
    plain = _rollout(config, seed=3, steps=20)
    sim = CrowdSimulation(config)
    sim.reset(np.random.default_rng(3))
    frames = []
    for _ in range(20):
        sim.lookahead(12)
        sim.step(np.array([[0.4, 0.3]]))
        frames.append(np.concatenate([sim.humans.positions, sim.robots.positions]))
    np.testing.assert_array_equal(plain, np.array(frames))


def test_numpy_and_numba_kernels_agree():
    walls = np.array([[[-3.0, -2.0], [3.0, -2.0]], [[0.0, -1.0], [0.0, 1.0]]])
    rng = np.random.default_rng(0)
    n, r = 7, 2
    sources = rng.normal(size=n + r) * 1.5 + 1j * rng.normal(size=n + r) * 1.5
    velocities = rng.normal(size=n + r) * 0.6 + 1j * rng.normal(size=n + r) * 0.6
    valid = np.ones((n, n + r), bool)
    valid[np.arange(n), r + np.arange(n)] = False
    valid[3, 0] = False
    out = {}
    for backend in ("numpy", "numba"):
        model = SocialForceModel(SocialForceConfig(backend=backend), walls)
        assert model.backend == backend
        model.set_pairs(valid)
        args = (sources[r:], velocities[r:], -sources[r:], np.full(n, 1.3))
        out[backend] = (
            model.accelerations(*args, sources, velocities, np.ones(n + r)),
            model.velocities_after(
                0.4, *args, np.full(n, 1.7), sources, velocities, np.ones(n + r)
            ),
        )
    np.testing.assert_allclose(out["numpy"][0], out["numba"][0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out["numpy"][1], out["numba"][1], rtol=1e-9, atol=1e-9)
    assert np.abs(out["numba"][1]).max() <= 1.7 + 1e-12


def test_field_of_view_weakens_forces_from_behind():
    # HM95's point pedestrians and potential strength
    config = SocialForceConfig(backend="numpy", use_body_radii=False, pedestrian_strength=2.1)
    model = SocialForceModel(config, np.zeros((0, 2, 2)))
    model.set_pairs(np.array([[True]]))
    # pedestrian at 0 walking +x; a standing neighbour 1 m ahead or 1 m behind
    ahead = model.accelerations(
        np.array([0j]),
        np.array([0j]),
        np.array([10 + 0j]),
        np.zeros(1),
        np.array([1 + 0j]),
        np.array([0j]),
        np.ones(1),
    )
    behind = model.accelerations(
        np.array([0j]),
        np.array([0j]),
        np.array([10 + 0j]),
        np.zeros(1),
        np.array([-1 + 0j]),
        np.array([0j]),
        np.ones(1),
    )
    assert ahead[0].real < 0 < behind[0].real  # pushed away from the neighbour
    assert abs(behind[0]) == pytest.approx(0.5 * abs(ahead[0]))  # c = 0.5 (HM95)
    # V0 / sigma * exp(-d / sigma) for a standing neighbour at d = 1 m
    assert abs(ahead[0]) == pytest.approx(2.1 / 0.3 * np.exp(-1 / 0.3))


def test_pedestrian_walks_to_goal_and_stops_without_new_goals():
    layout = ScenarioLayout(
        human_starts=np.array([[-3.0, 0.0]]),
        human_goals=np.array([[3.0, 0.0]]),
        desired_speeds=np.array([1.2]),
    )
    sim = CrowdSimulation({"new_goal_on_arrival": False, "num_robots": 0})
    sim.reset(np.random.default_rng(0), num_robots=0, layout=layout)
    speeds = []
    for _ in range(40):
        sim.step(np.zeros((0, 2)))
        speeds.append(np.linalg.norm(sim.humans.velocities[0]))
    assert np.linalg.norm(sim.humans.positions[0] - [3.0, 0.0]) < 0.35
    assert max(speeds) <= 1.2 * 1.3 + 1e-9
    assert speeds[-1] < 0.05


def _head_on(visible: bool) -> tuple[float, list]:
    layout = ScenarioLayout(
        human_starts=np.array([[-3.0, 0.0]]),
        human_goals=np.array([[4.0, 0.0]]),
        robot_starts=np.array([[0.5, 0.05]]),
        robot_goals=np.array([[0.5, 3.0]]),
        desired_speeds=np.array([1.2]),
    )
    # no burn-in: the episode must start from this head-on layout
    sim = CrowdSimulation({"robot_visible": visible, "new_goal_on_arrival": False, "burn_in": 0.0})
    sim.reset(np.random.default_rng(0), layout=layout)
    collisions, closest = [], np.inf
    for _ in range(20):
        collisions += sim.step(np.zeros((1, 2)))
        closest = min(closest, np.linalg.norm(sim.humans.positions[0] - sim.robots.positions[0]))
    return closest, collisions


def test_visible_robot_is_avoided_invisible_one_is_walked_into():
    closest_visible, hits_visible = _head_on(True)
    closest_invisible, hits_invisible = _head_on(False)
    assert not [c for c in hits_visible if c.kind == "robot-human"]
    assert closest_visible > 0.6
    assert [c for c in hits_invisible if c.kind == "robot-human" and (c.a, c.b) == (0, 0)]
    assert closest_invisible < closest_visible


@pytest.mark.parametrize("scenario", SOCIAL_SCENARIOS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_spawns_never_overlap_each_other_or_walls(scenario, seed):
    config = CrowdConfig(scenario=scenario, num_humans=12)
    layout = make_scenario(scenario, config).generate(np.random.default_rng(seed), 12, 2)
    bodies = np.concatenate([layout.robot_starts, layout.human_starts])
    gaps = np.linalg.norm(bodies[:, None] - bodies[None], axis=-1) + np.eye(len(bodies)) * 99
    assert gaps.min() >= 0.6
    assert wall_clearance(bodies, layout).min() >= 0.3
    assert wall_clearance(layout.human_goals, layout).min() >= 0.3


def test_doorway_pedestrians_pass_the_door():
    sim = CrowdSimulation({"scenario": "doorway", "num_humans": 6, "new_goal_on_arrival": False})
    sim.reset(np.random.default_rng(0))
    start_side = np.sign(sim.humans.positions[:, 0])
    for _ in range(100):
        sim.step(np.zeros((1, 2)))
    crossed = np.sign(sim.humans.positions[:, 0]) != start_side
    assert crossed.sum() >= 5
    assert np.abs(sim.humans.positions).max() < 6.5  # nobody left the rooms


def test_history_frames_at_frame_period_with_other_control_step():
    sim = CrowdSimulation({"dt": 0.2, "physics_substeps": 1, "force_updates": 1, "num_humans": 3})
    sim.reset(np.random.default_rng(0))
    trail = [sim.humans.positions]
    for k in range(1, 9):
        sim.step(np.zeros((1, 2)))
        if k % 2 == 0:
            trail.append(sim.humans.positions)
    positions, present = sim.history.last(5)
    np.testing.assert_allclose(positions, np.array(trail))
    assert present.all()


def test_lookahead_matches_future_without_contacts():
    layout = ScenarioLayout(
        human_starts=np.array([[-4.0, -3.0], [4.0, 3.0]]),
        human_goals=np.array([[4.0, -3.0], [-4.0, 3.0]]),
        robot_starts=np.array([[0.0, 0.0]]),
        robot_goals=np.array([[0.0, 1.0]]),
    )
    sim = CrowdSimulation({"new_goal_on_arrival": True})
    sim.reset(np.random.default_rng(0), layout=layout)
    sim.step(np.array([[0.0, 0.1]]))
    predicted = sim.lookahead(12)
    future = []
    for _ in range(12):
        sim.step(np.array([[0.0, 0.1]]))
        future.append(sim.humans.positions)
    np.testing.assert_allclose(predicted, np.array(future), atol=1e-9)


def test_several_robots_and_robot_robot_collision():
    layout = ScenarioLayout(
        robot_starts=np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 3.0]]),
        robot_goals=np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, -3.0]]),
    )
    sim = CrowdSimulation({"num_humans": 0})
    sim.reset(np.random.default_rng(0), layout=layout)
    collisions = []
    for _ in range(5):
        collisions += sim.step(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]]))
    assert [(c.kind, c.a, c.b) for c in collisions] == [("robot-robot", 0, 1)]
    assert sim.robots.positions.shape == (3, 2)


def test_all_scenarios_registered():
    names = available_scenarios()
    for name in [*SOCIAL_SCENARIOS, "replay_eth", "replay_hotel", "replay_univ", "replay_zara1"]:
        assert name in names


# ---------------------------------------------------------------- bad input
def test_impossible_spawn_is_reported():
    sim = CrowdSimulation({"num_humans": 60, "layout": {"circle_radius": 1.0, "spawn_noise": 0.1}})
    with pytest.raises(SimulationError, match=r"cannot place human .* of 60"):
        sim.reset(np.random.default_rng(0))


def test_goal_inside_wall_is_reported():
    layout = ScenarioLayout(
        walls=np.array([[[-2.0, 1.0], [2.0, 1.0]]]),
        human_starts=np.array([[0.0, -1.0]]),
        human_goals=np.array([[0.5, 1.05]]),
    )
    with pytest.raises(SimulationError, match=r"human goal 0 .* inside a wall"):
        CrowdSimulation().reset(np.random.default_rng(0), num_robots=0, layout=layout)
    layout.human_goals = np.array([[0.0, 3.0]])
    layout.obstacles = [np.array([[-1.0, 2.0], [1.0, 2.0], [1.0, 4.0], [-1.0, 4.0]])]
    with pytest.raises(SimulationError, match=r"human goal 0 .* inside a wall or"):
        CrowdSimulation().reset(np.random.default_rng(0), num_robots=0, layout=layout)


def test_overlapping_given_spawns_are_reported():
    layout = ScenarioLayout(
        human_starts=np.array([[0.0, 0.0], [0.3, 0.0]]), human_goals=np.zeros((2, 2))
    )
    with pytest.raises(SimulationError, match="human 0 and human 1 overlap"):
        CrowdSimulation().reset(np.random.default_rng(0), num_robots=0, layout=layout)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_robot_velocity_is_rejected(bad):
    sim = CrowdSimulation()
    sim.reset(np.random.default_rng(0))
    with pytest.raises(SimulationError, match=r"robot_velocities\[0\].*not finite"):
        sim.step(np.array([[0.0, bad]]))
    with pytest.raises(SimulationError, match="shape"):
        sim.step(np.zeros((2, 2)))


def test_non_finite_state_is_reported():
    sim = CrowdSimulation({"num_humans": 3})
    sim.reset(np.random.default_rng(0))
    sim._world._bodies[2].position = (float("nan"), 0.0)  # corrupt human 1
    with pytest.raises(SimulationError, match=r"human \d became NaN"):
        sim.step(np.zeros((1, 2)))


def test_nan_in_given_layout_is_reported():
    layout = ScenarioLayout(human_starts=np.array([[np.nan, 0.0]]), human_goals=np.zeros((1, 2)))
    with pytest.raises(SimulationError, match="human start 0 is not finite"):
        CrowdSimulation().reset(np.random.default_rng(0), num_robots=0, layout=layout)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"human_radius": -0.3}, "human_radius"),
        ({"dt": 0.0}, r"dt must be > 0"),
        ({"physics_substeps": 0}, "physics_substeps"),
        ({"social_force": {"relaxation_time": 0.0}}, "relaxation_time"),
        ({"num_humnas": 3}, "num_humnas.*num_humans"),
        ({"scenario": "nowhere"}, "unknown scenario 'nowhere'"),
        ({"physics_substeps": 3, "force_updates": 2}, "multiple of"),
    ],
)
def test_impossible_config_is_reported(overrides, match):
    with pytest.raises(ConfigError, match=match):
        CrowdSimulation(overrides)


def test_step_before_reset():
    with pytest.raises(SimulationError, match="reset"):
        CrowdSimulation().step(np.zeros((1, 2)))


def test_corridor_walls_hold_everyone_inside():
    sim = CrowdSimulation({"scenario": "corridor", "num_humans": 16})
    sim.reset(np.random.default_rng(4))
    half_width = sim.config.layout.corridor_width / 2
    half_length = sim.config.layout.corridor_length / 2
    for _ in range(100):
        sim.step(np.array([[0.8, 0.0]]))
        positions = sim.humans.positions
        between = np.abs(positions[:, 0]) <= half_length  # walkers leave and enter at the ends
        assert (np.abs(positions[between, 1]) < half_width).all()
    assert len(sim.walls) == 2 and len(sim.walls[0]) == 2


def test_circle_crossing_robot_follows_crowdnav_convention():
    sim = CrowdSimulation({"num_humans": 5})
    sim.reset(np.random.default_rng(0))
    np.testing.assert_allclose(sim.robots.positions, [[0.0, -4.0]], atol=1e-12)
    np.testing.assert_allclose(sim.robots.goals, [[0.0, 4.0]], atol=1e-12)
    np.testing.assert_allclose(sim.humans.goals, -sim.layout.human_starts)
    radius = np.linalg.norm(sim.layout.human_starts, axis=1)
    assert (np.abs(radius - 4.0) <= 0.5 * np.sqrt(2) + 1e-9).all()


def test_a_new_scenario_is_a_class_not_a_switch():
    from crowdnav_geo.crowd import SCENARIOS, Scenario, register_scenario

    @register_scenario
    class TwoPeopleScenario(Scenario):
        name = "test_two_people"

        def generate(self, rng, num_humans, num_robots):
            return ScenarioLayout(
                human_starts=np.array([[-2.0, 0.0], [2.0, 0.5]]),
                human_goals=np.array([[2.0, 0.0], [-2.0, 0.5]]),
                robot_starts=np.tile([0.0, -3.0], (num_robots, 1)),
                robot_goals=np.tile([0.0, 3.0], (num_robots, 1)),
            )

    try:
        sim = CrowdSimulation({"scenario": "test_two_people"})
        sim.reset(np.random.default_rng(0))
        sim.step(np.zeros((1, 2)))
        assert sim.humans.positions.shape == (2, 2)
    finally:
        SCENARIOS.pop("test_two_people")
