from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.sim import (
    AgentKind,
    HistoryBuffer,
    World,
    point_segment_distances,
    points_in_polygon,
)


def test_sim_imports_no_torch_or_pygame():
    # gymnasium is imported by the package root (environment registration), not by sim/crowd.
    code = (
        "import sys, crowdnav_geo.sim, crowdnav_geo.crowd; "
        "bad = [m for m in ('torch', 'pygame') if m in sys.modules]; "
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_sim_and_crowd_sources_import_no_gym_torch_pygame():
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[2] / "crowdnav_geo"
    pattern = re.compile(r"^\s*(import|from)\s+(gymnasium|gym|torch|pygame)\b", re.M)
    for folder in ("sim", "crowd"):
        for source in (root / folder).glob("*.py"):
            assert not pattern.search(source.read_text()), source


def _world(physics_dt: float = 0.2) -> World:
    world = World(physics_dt)
    world.add_walls(np.array([[[-5.0, -2.0], [5.0, -2.0]]]))
    world.add_agents(AgentKind.ROBOT, np.array([[-2.0, 0.0]]), np.array([0.3]), np.array([80.0]))
    world.add_agents(
        AgentKind.HUMAN, np.array([[2.0, 0.0], [4.0, 3.0]]), np.full(2, 0.3), np.full(2, 80.0)
    )
    return world


def _drive(world: World, steps: int, robot_velocity: complex) -> list:
    collisions = []
    for _ in range(steps):
        _, velocities = world.read_state_complex()
        velocities[0] = robot_velocity
        world.substep(velocities, np.zeros_like(velocities))
        collisions += world.pop_collisions()
    return collisions


def test_robot_human_collision_is_recorded_once_with_indices_and_time():
    world = _world()
    collisions = _drive(world, 20, 1.0 + 0j)
    robot_human = [c for c in collisions if c.kind == "robot-human"]
    assert len(robot_human) == 1
    hit = robot_human[0]
    assert (hit.a, hit.b) == (0, 0)
    # centres start 4 m apart and touch at 0.6 m, after 3.4 m at 1 m/s (sub-step granularity)
    assert 3.2 <= hit.time <= 3.8


def test_robot_wall_collision_and_robot_stays_on_its_side():
    world = _world()
    collisions = _drive(world, 30, -1.0j)
    assert any(c.kind == "robot-wall" and c.a == 0 and c.b == 0 for c in collisions)
    positions, _ = world.read_state()
    assert positions[0, 1] > -2.0  # pushed back, not through the wall


def test_force_drives_a_body_like_newton():
    world = World(0.1)
    world.add_agents(AgentKind.HUMAN, np.array([[0.0, 0.0]]), np.array([0.3]), np.array([80.0]))
    positions, velocities = world.read_state_complex()
    for _ in range(10):  # 80 N on 80 kg for 1 s -> 1 m/s
        world.substep(velocities, np.array([80.0 + 0j]))
        positions, velocities = world.read_state_complex()
    assert velocities[0] == pytest.approx(1.0 + 0j)
    # pymunk moves with the velocity at the start of a step: sum_{k<10} 0.1 k * 0.1 = 0.45 m
    assert positions[0].real == pytest.approx(0.45)


def test_fast_batch_io_matches_public_pymunk_api():
    results = []
    for fast in (True, False):
        world = _world()
        world.read_state()
        world._io.fast = fast
        for k in range(25):
            _, velocities = world.read_state_complex()
            velocities[0] = 1.0 + 0.1j
            forces = np.array([0j, -40.0 + 5j * k, 3.0 - 2j])
            world.substep(velocities, forces)
        results.append(world.read_state())
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])


def test_kinematic_switch_keeps_rows():
    world = _world()
    world.set_kinematic(1, True)
    world.teleport(np.array([2]), np.array([[7.0, 7.0]]))
    positions, _ = world.read_state()
    np.testing.assert_allclose(positions, [[-2.0, 0.0], [2.0, 0.0], [7.0, 7.0]])
    assert world.is_kinematic().tolist() == [False, True, False]


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan")])
def test_bad_physics_dt(dt):
    with pytest.raises(ConfigError, match="physics_dt"):
        World(dt)


def test_history_ring_buffer_order_padding_and_wraparound():
    history = HistoryBuffer(capacity=4, num_agents=2)
    history.append(np.zeros((2, 2)) + 1, np.array([True, False]))
    positions, present = history.last(3)
    assert present.tolist() == [[False, False], [False, False], [True, False]]
    assert positions[2, 0, 0] == 1 and positions[:2].sum() == 0
    for k in range(2, 8):
        history.append(np.full((2, 2), float(k)), np.array([True, True]))
    positions, present = history.last(4)
    assert positions[:, 0, 0].tolist() == [4.0, 5.0, 6.0, 7.0]
    assert present.all()
    with pytest.raises(ValueError):
        history.last(5)


def test_point_segment_distance_and_polygon():
    segments = np.array([[[0.0, 0.0], [2.0, 0.0]], [[0.0, 0.0], [0.0, 2.0]]])
    points = np.array([[1.0, 1.0], [3.0, 0.0], [-1.0, -1.0]])
    expected = [[1.0, 1.0], [1.0, 3.0], [np.sqrt(2), np.sqrt(2)]]
    np.testing.assert_allclose(point_segment_distances(points, segments), expected)
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    assert points_in_polygon(points, square).tolist() == [True, False, False]


@pytest.mark.parametrize("too_fast", [False, True])
def test_teleported_state_is_what_a_read_returns(too_fast):
    world = _world(0.1)
    _drive(world, 3, 0.8 + 0.2j)
    if too_fast:  # a human above the speed limit: both paths must limit it the same way
        world._bodies[1].velocity = (3.0 * world.max_speed, 1.0)
    before = world.read_state_complex()
    moves = [(np.array([0]), np.array([1.0e4 + 0.5j])), (np.array([2]), np.array([-3.25 + 1.5j]))]
    for rows, points in moves:
        world.teleport(rows, points.view(np.float64).reshape(-1, 2))
    built = world.teleported_state(before, moves)
    read = world.read_state_complex()
    assert built[0].tobytes() == read[0].tobytes()
    assert built[1].tobytes() == read[1].tobytes()
    assert built[0][[0, 2]].tolist() == [1.0e4 + 0.5j, -3.25 + 1.5j]
    assert built[1][[0, 2]].tolist() == [0j, 0j]
    assert abs(built[1][1]) <= world.max_speed * (1 + 1e-12)


def test_history_complex_appends_equal_xy_appends():
    rng = np.random.default_rng(3)
    xy = HistoryBuffer(capacity=4, num_agents=3)
    by_complex = HistoryBuffer(capacity=4, num_agents=3)
    for _ in range(11):  # past the wrap-around, twice
        points, present = rng.normal(size=(3, 2)), rng.random(3) < 0.7
        xy.append(points, present)
        by_complex.append_complex(points[:, 0] + 1j * points[:, 1], present)
        for frames in (1, 3, 4):
            a, b = xy.last(frames), by_complex.last(frames)
            assert a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes()


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_history_copies_append_into_their_own_buffer(how):
    import copy
    import pickle

    history = HistoryBuffer(capacity=3, num_agents=2)
    history.append(np.ones((2, 2)), np.array([True, True]))
    twin = copy.deepcopy(history) if how == "deepcopy" else pickle.loads(pickle.dumps(history))
    twin.append_complex(np.array([2 + 3j, 4 + 5j]), np.array([True, False]))
    twin.append(np.full((2, 2), 7.0), np.array([False, True]))
    positions, present = twin.last(3)
    assert positions.tolist() == [[[1, 1], [1, 1]], [[2, 3], [4, 5]], [[7, 7], [7, 7]]]
    assert present.tolist() == [[True, True], [True, False], [False, True]]
    assert history.last(1)[0].tolist() == [[[1, 1], [1, 1]]]  # the original is untouched
    assert len(history) == 1 and len(twin) == 3
