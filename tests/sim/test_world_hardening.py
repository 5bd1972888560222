"""Bounded speeds, buffer reuse without cycles, copies of a world that keep reporting contacts."""

from __future__ import annotations

import copy
import gc
import pickle
import weakref

import numpy as np
import pytest

from crowdnav_geo.sim import AgentKind, World
from crowdnav_geo.sim.world import _BUFFERS, MAX_BODY_SPEED_MS


def _pair_world() -> World:
    world = World(0.1)
    world.add_walls(np.array([[[-5.0, -2.0], [5.0, -2.0]]]))
    world.add_agents(AgentKind.ROBOT, np.array([[-2.0, 0.0]]), np.array([0.3]), np.array([80.0]))
    world.add_agents(
        AgentKind.HUMAN,
        np.array([[2.0, 0.0], [0.4, 0.0]]),
        np.full(2, 0.3),
        np.full(2, 80.0),
        kinematic=np.array([False, True]),
    )
    return world


def test_a_fast_kinematic_body_cannot_throw_a_dynamic_one():
    # A kinematic body arriving at 1e5 m/s on top of a dynamic one: pymunk hands the dynamic body
    # that speed through the contact; the world slows it to MAX_BODY_SPEED_MS.
    world = World(0.1)
    world.add_agents(AgentKind.HUMAN, np.array([[0.0, 0.0]]), np.array([0.3]), np.array([80.0]))
    world.add_agents(
        AgentKind.HUMAN, np.array([[-1e4, 0.0]]), [0.3], [80.0], kinematic=np.array([True])
    )
    velocities = np.array([0j, 1e5 + 0j])
    positions, velocities = world.advance(velocities, np.zeros(2, complex))
    assert abs(positions[1] - (-0.0)) < 0.5  # the kinematic body arrived on top of the other
    assert abs(velocities[0]) <= MAX_BODY_SPEED_MS + 1e-9
    body = world._bodies[0]
    assert abs(complex(*body.velocity)) <= MAX_BODY_SPEED_MS + 1e-9
    before = positions[0]
    positions, _ = world.advance(np.array([velocities[0], 0j]), np.zeros(2, complex))
    assert abs(positions[0] - before) <= MAX_BODY_SPEED_MS * 0.1 + 0.6  # speed x dt + overlap


def test_max_speed_must_be_positive():
    from crowdnav_geo.errors import ConfigError

    with pytest.raises(ConfigError, match="max_speed"):
        World(0.1, max_speed=float("nan"))


def test_worlds_are_freed_without_the_cycle_collector_and_reuse_buffers():
    World(0.1)  # fill the pool once
    gc.collect()
    pooled = {kind: len(buffers) for kind, buffers in _BUFFERS.free.items()}
    gc.disable()
    try:
        refs = []
        for _ in range(50):
            world = _pair_world()
            world.advance(np.zeros(3, complex), np.zeros(3, complex))
            refs.append(weakref.ref(world))
            del world
        assert all(ref() is None for ref in refs)  # freed by reference counting alone
    finally:
        gc.enable()
    assert {kind: len(buffers) for kind, buffers in _BUFFERS.free.items()} == pooled


def _run(world: World, steps: int) -> tuple[list[np.ndarray], list]:
    trail, collisions = [], []
    for _ in range(steps):
        _, velocities = world.read_state_complex()
        velocities[0] = 1.0 + 0j  # the robot drives into the human at x = 2
        world.substep(velocities, np.zeros_like(velocities))
        trail.append(world.read_state_complex()[0])
        collisions += world.pop_collisions()
    return trail, collisions


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_world_reproduces_the_trajectory_and_collisions(how):
    world = _pair_world()
    _run(world, 5)
    clone = copy.deepcopy(world) if how == "deepcopy" else pickle.loads(pickle.dumps(world))
    trail, collisions = _run(world, 40)
    clone_trail, clone_collisions = _run(clone, 40)
    assert any(c.kind == "robot-human" for c in collisions)
    assert clone_collisions == collisions
    np.testing.assert_array_equal(np.array(clone_trail), np.array(trail))


def test_a_freed_world_frees_its_pymunk_space_at_once():
    # pymunk's collision handlers keep the space in a reference cycle; a world per episode used to
    # pile spaces (and their C memory) up until the cycle collector ran.
    gc.disable()
    try:
        refs = []
        for _ in range(20):
            world = _pair_world()
            world.advance(np.zeros(3, complex), np.zeros(3, complex))
            refs.append(weakref.ref(world.space))
            del world
        assert all(ref() is None for ref in refs)
    finally:
        gc.enable()
