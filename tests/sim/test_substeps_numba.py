"""Compiled sub-steps: the same states, contacts and history as the Python sub-step loop."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import crowdnav_geo.crowd.simulation as simulation_module
from crowdnav_geo.crowd import CrowdSimulation
from crowdnav_geo.sim.substeps_numba import load_substeps_kernel
from crowdnav_geo.sim.world import World


def _run(
    config: dict[str, Any], steps: int, compiled: bool, monkeypatch: pytest.MonkeyPatch, **opts: Any
) -> tuple[list[np.ndarray], list[Any], int]:
    """(per-step state bytes, collisions, compiled sub-steps run) of a seeded simulation."""
    with monkeypatch.context() as patch:
        if not compiled:
            patch.setattr(simulation_module, "load_substeps_kernel", lambda: None)
        ran = [0]
        run_substeps = World.run_substeps

        def counting(self: World, *args: Any) -> Any:
            result = run_substeps(self, *args)
            ran[0] += 0 if result is None else result[0]
            return result

        patch.setattr(World, "run_substeps", counting)
        sim = CrowdSimulation(config)
        sim.reset(np.random.default_rng(5))
        if "max_speed" in opts:  # a low cap, so that the speed limit acts
            sim._require_world().max_speed = opts["max_speed"]
            sim._require_world()._max_speed_sq = opts["max_speed"] ** 2
        rng = np.random.default_rng(9)
        states, collisions = [], []
        for _ in range(steps):
            # the robot heads into the crowd's centre, so that it collides now and then
            goal = -sim.robots.positions[0] * 0.2 + rng.uniform(-0.5, 0.5, 2)
            speed = min(1.0, float(np.hypot(*goal)))
            command = goal / max(float(np.hypot(*goal)), 1e-9) * speed
            collisions += sim.step(command[None, :])
            humans = sim.humans
            frames, present = sim.history.last(8)
            states.append(
                np.concatenate(
                    [
                        sim.robots.positions.ravel(),
                        humans.positions.ravel(),
                        humans.velocities.ravel(),
                        np.asarray(frames).ravel(),
                        np.asarray(present, dtype=float).ravel(),
                    ]
                )
            )
        return states, collisions, ran[0]


CASES = {
    "default": ({"num_humans": 6}, {}),
    "20 humans": ({"num_humans": 20}, {}),
    "frames inside a sub-step": (
        {"num_humans": 6, "dt": 0.25, "physics_substeps": 3, "force_updates": 3},
        {},
    ),
    "two force updates": ({"num_humans": 6, "force_updates": 2}, {}),
    "stop at the goal": ({"num_humans": 6, "new_goal_on_arrival": False}, {}),
    "speed limit acting": ({"num_humans": 6}, {"max_speed": 0.8}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_substeps_match_the_python_loop(case: str, monkeypatch: pytest.MonkeyPatch):
    assert load_substeps_kernel() is not None, "numba is installed with the test extras"
    config, opts = CASES[case]
    config = {"behavior": "social_force", **config}
    python, python_hits, python_ran = _run(config, 120, False, monkeypatch, **opts)
    compiled, compiled_hits, compiled_ran = _run(config, 120, True, monkeypatch, **opts)
    assert python_ran == 0
    assert compiled_ran >= 100 * config.get("physics_substeps", 4)  # the compiled path ran
    assert len(python) == len(compiled)
    for step, (a, b) in enumerate(zip(python, compiled, strict=True)):
        assert a.tobytes() == b.tobytes(), f"step {step} differs"
    assert python_hits == compiled_hits


def test_the_default_run_has_contacts_and_presence_changes(monkeypatch: pytest.MonkeyPatch):
    """The comparison above covers collisions and entries (else it would prove little)."""
    sim_config = {"behavior": "social_force", "num_humans": 6}
    states, collisions, _ = _run(sim_config, 120, True, monkeypatch)
    assert collisions, "the robot should bump into someone in 120 steps"
    presence = np.array([s[-6:] for s in states])  # the newest frame's presence
    assert (presence == 0).any(), "someone should leave and come back in 48 s"


def test_orca_crowds_keep_the_python_loop(monkeypatch: pytest.MonkeyPatch):
    _, _, ran = _run({"behavior": "orca", "num_humans": 5}, 10, True, monkeypatch)
    assert ran == 0


def test_a_moved_read_array_is_read_again(monkeypatch: pytest.MonkeyPatch):
    """If pymunk reallocated its read array mid-call, the world reads through the public path."""
    config = {"behavior": "social_force", "num_humans": 6}
    kernel = load_substeps_kernel()
    assert kernel is not None

    def one_and_moved(*args: Any) -> tuple[int, int]:
        # one sub-step stepped and read into pymunk's array, reported as "array moved"
        args = list(args)
        args[13] = 1  # count
        done, _ = kernel(*args)
        return done, -1

    reference, _, _ = _run(config, 40, True, monkeypatch)
    monkeypatch.setattr(simulation_module, "load_substeps_kernel", lambda: one_and_moved)
    moved, _, ran = _run(config, 40, True, monkeypatch)
    assert ran >= 40 * 4
    for step, (a, b) in enumerate(zip(reference, moved, strict=True)):
        assert a.tobytes() == b.tobytes(), f"step {step} differs"
