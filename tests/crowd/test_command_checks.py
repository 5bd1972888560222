"""Robot commands the simulation refuses: not real numbers, or fast enough to tunnel."""

from __future__ import annotations

import numpy as np
import pytest

from crowdnav_geo.crowd import CrowdSimulation
from crowdnav_geo.errors import SimulationError
from crowdnav_geo.sim.world import WALL_THICKNESS_M, safe_substep_distance


def _sim(**config) -> CrowdSimulation:
    sim = CrowdSimulation({"num_humans": 2, **config})
    sim.reset(np.random.default_rng(0))
    return sim


@pytest.mark.parametrize(
    "command", [np.array([[1j, 0.0]]), [["1", "0"]], np.array([[True, False]])]
)
def test_commands_that_are_not_real_numbers(command):
    with pytest.raises(SimulationError, match="real numbers"):
        _sim().step(command)


def test_the_safe_speed_follows_the_substep():
    assert safe_substep_distance(0.3, 0.3) == pytest.approx(0.3)
    assert safe_substep_distance(0.3, 1.0) == pytest.approx(0.3 + WALL_THICKNESS_M)
    sim = _sim()
    sim.step(np.array([[3.0, 0.0]]))  # 0.3 m per 0.1 s sub-step: the limit
    with pytest.raises(SimulationError, match="physics_substeps"):
        sim.step(np.array([[3.1, 0.0]]))
    fine = _sim(physics_substeps=8)
    fine.step(np.array([[6.0, 0.0]]))
