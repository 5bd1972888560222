"""The per-step clearances of :meth:`CrowdState.build` and the ``crowd`` observation, compiled.

At a few dozen humans the numpy versions' twenty-odd calls each (differences, squares, a root,
a stable argsort, gathers, a clip in two passes) cost more than their arithmetic. These kernels
make one pass with the same operations in the same order, so their outputs are bit-identical
(``tests/envs/test_observe_numba.py`` checks it):

- the clearance kernel: ``sqrt(dx*dx + dy*dy)`` (numpy's sum of the two squares), minus the
  human's radius, minus the robot's; inf for absent humans; their minimum with NaN propagated;
- the observation kernel: the K nearest present humans by a stable selection under numpy's sort
  order (ties keep index order, NaN after inf), the sensor range test on ``hypot`` (libm's, as
  numpy's), float64 values rounded to float32 by the assignment, the forecasts' positions
  less the robot's in float32, and last the clip to the bounds as ``np.maximum`` then
  ``np.minimum`` (a NaN stays NaN; -0.0 against a bound of 0.0 gives the bound).

:func:`load_clearance_kernel` and :func:`load_observe_kernel` return None without numba; the
callers then use numpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from crowdnav_geo.compiled import compile_kernel


def _clearance_kernel(
    robot_position: np.ndarray,
    human_positions: np.ndarray,
    radii: np.ndarray,
    robot_radius: float,
    present: np.ndarray,
    offsets: np.ndarray,
    clearance: np.ndarray,
) -> float:
    """Fill ``offsets`` [H, 2] m and ``clearance`` [H] m; return the smallest clearance [m].

    Args:
        robot_position: float64 [2] m.
        human_positions: float64 [H, 2] m.
        radii: float64 [H] m, the humans' radii.
        robot_radius: m.
        present: bool [H].
        offsets: float64 [H, 2] out: human position minus robot position [m].
        clearance: float64 [H] out: centre distance minus both radii [m], inf for absent humans.

    Returns:
        The minimum of ``clearance`` (NaN if any is NaN; inf for H = 0).
    """
    rx = robot_position[0]
    ry = robot_position[1]
    smallest = math.inf
    for h in range(human_positions.shape[0]):
        dx = human_positions[h, 0] - rx
        dy = human_positions[h, 1] - ry
        offsets[h, 0] = dx
        offsets[h, 1] = dy
        distance = np.sqrt(dx * dx + dy * dy)
        distance -= radii[h]
        distance -= robot_radius
        if not present[h]:
            distance = math.inf
        clearance[h] = distance
        if distance < smallest or distance != distance:  # np.minimum propagates NaN
            if smallest == smallest:
                smallest = distance
    return smallest


def _observe_kernel(
    buffer: np.ndarray,
    robot_position: np.ndarray,
    goal: np.ndarray,
    robot_velocity: np.ndarray,
    robot: tuple[float, float, float, float],
    offsets: np.ndarray,
    velocities: np.ndarray,
    radii: np.ndarray,
    clearance: np.ndarray,
    present: np.ndarray,
    forecast_mask: np.ndarray,
    forecast_table: np.ndarray,
    k: int,
    sensor: float,
    bounds: np.ndarray,
) -> int:
    """Write a ``crowd`` observation into ``buffer``; return the number of humans shown.

    Args:
        buffer: float32 [8 + K * (8 + 5 F)] out: the ``crowd`` keys in order, robot [8], humans
            [K * 6], human_mask [K], forecasts [K * F * 5], forecast_mask [K], clipped.
        robot_position: float64 [2] m.
        goal: float64 [2] m.
        robot_velocity: float64 [2] m/s.
        robot: (radius [m], preferred speed [m/s], cos(heading), sin(heading)).
        offsets: float64 [H, 2] m, human minus robot position.
        velocities: float64 [H, 2] m/s.
        radii: float64 [H] m.
        clearance: float64 [H] m, inf for absent humans.
        present: bool [H].
        forecast_mask: bool [H], the humans forecast.
        forecast_table: float32 [H, F, 5], :meth:`HumanForecast.table`.
        k: K, the most humans shown.
        sensor: range [m] beyond which a human is not shown, or negative for no range.
        bounds: float32 [2, 8 + K * (8 + 5 F)], the buffer's lower and upper bounds.

    Returns:
        N, the number of humans shown; -1 (nothing written) if the shapes disagree.
    """
    humans, frames = present.shape[0], forecast_table.shape[1]
    size = 8 + k * (8 + 5 * frames)
    if (
        offsets.shape[0] != humans
        or velocities.shape[0] != humans
        or radii.shape[0] != humans
        or clearance.shape[0] != humans
        or forecast_mask.shape[0] != humans
        or forecast_table.shape[0] != humans
        or offsets.shape[1] != 2
        or velocities.shape[1] != 2
        or forecast_table.shape[2] != 5
        or robot_position.shape[0] != 2
        or goal.shape[0] != 2
        or robot_velocity.shape[0] != 2
        or buffer.shape[0] != size
        or bounds.shape[1] != size
    ):
        return -1
    buffer[:] = 0.0
    buffer[0] = goal[0] - robot_position[0]
    buffer[1] = goal[1] - robot_position[1]
    buffer[2] = robot_velocity[0]
    buffer[3] = robot_velocity[1]
    radius, preferred_speed, cos_heading, sin_heading = robot
    buffer[4] = radius
    buffer[5] = preferred_speed
    buffer[6] = cos_heading
    buffer[7] = sin_heading
    count = 0
    for h in range(humans):
        if present[h]:
            count += 1
    chosen = min(k, count)
    order = np.empty(chosen, np.int64)
    filled = 0
    # insertion into ``order`` under numpy's sort order of floats (a < b, NaN after everything),
    # after equal keys: the head of a stable argsort
    for h in range(humans if chosen else 0):
        key = clearance[h]
        if filled == chosen:
            last = clearance[order[chosen - 1]]
            if not (key < last or (last != last and key == key)):
                continue
        slot = filled if filled < chosen else chosen - 1
        while slot > 0:
            before = clearance[order[slot - 1]]
            if not (key < before or (before != before and key == key)):
                break
            order[slot] = order[slot - 1]
            slot -= 1
        order[slot] = h
        if filled < chosen:
            filled += 1
    shown = 0
    for j in range(chosen):
        h = order[j]
        if sensor < 0.0 or math.hypot(offsets[h, 0], offsets[h, 1]) <= sensor:
            order[shown] = h
            shown += 1
    forecasts = 8 + 7 * k
    robot_x, robot_y = np.float32(robot_position[0]), np.float32(robot_position[1])
    for j in range(shown):
        h = order[j]
        row = 8 + 6 * j
        buffer[row] = offsets[h, 0]
        buffer[row + 1] = offsets[h, 1]
        buffer[row + 2] = velocities[h, 0]
        buffer[row + 3] = velocities[h, 1]
        buffer[row + 4] = radii[h]
        buffer[row + 5] = 1.0
        buffer[8 + 6 * k + j] = 1.0
        if not forecast_mask[h]:
            continue  # its slot stays zero
        for t in range(frames):
            cell = forecasts + 5 * (frames * j + t)
            buffer[cell] = forecast_table[h, t, 0] - robot_x  # float32, as numpy subtracts
            buffer[cell + 1] = forecast_table[h, t, 1] - robot_y
            for column in range(2, 5):
                buffer[cell + column] = forecast_table[h, t, column]
        buffer[forecasts + 5 * frames * k + j] = 1.0
    for i in range(size):
        # np.maximum, then np.minimum: a NaN stays NaN, and a tie (0.0 against -0.0) gives the
        # bound, as numpy's loops do
        value = buffer[i]
        low, high = bounds[0, i], bounds[1, i]
        if not (value > low or value != value):
            value = low
        if not (value < high or value != value):
            value = high
        buffer[i] = value
    return shown


def _warm_up_clearance(compiled: Callable[..., Any]) -> None:
    for humans in (0, 2):
        positions, radii = np.zeros((humans, 2)), np.zeros(humans)
        outputs = (np.empty((humans, 2)), np.empty(humans))
        compiled(np.zeros(2), positions, radii, 0.3, np.ones(humans, bool), *outputs)


def _warm_up_observe(compiled: Callable[..., Any]) -> None:
    k, humans, frames = 2, 3, 12
    size = 8 + k * (8 + 5 * frames)
    two, rows, column = np.zeros(2), np.zeros((humans, 2)), np.zeros(humans)
    robot = (0.3, 1.0, 1.0, 0.0)
    compiled(
        np.zeros(size, np.float32),
        *(two, two, two, robot, rows, rows, column, column, np.ones(humans, bool)),
        *(np.ones(humans, bool), np.zeros((humans, frames, 5), np.float32)),
        *(k, -1.0, np.zeros((2, size), np.float32)),
    )


@cache
def load_clearance_kernel() -> Callable[..., Any] | None:
    """The compiled clearance kernel (cached on disk by numba), or None without numba."""
    return compile_kernel(_clearance_kernel, "clearances", warm_up=_warm_up_clearance)


@cache
def load_observe_kernel() -> Callable[..., Any] | None:
    """The compiled observation kernel (cached on disk by numba), or None without numba."""
    return compile_kernel(_observe_kernel, "crowd observation", warm_up=_warm_up_observe)
