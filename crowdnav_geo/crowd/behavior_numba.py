"""Departures and returns of goal-seeking pedestrians in one compiled pass.

:meth:`~crowdnav_geo.crowd.behavior.GoalSeekingBehavior.update` finds, on every control step, who
reached its goal, who walked out past the exit margin (and is parked), and who has been away long
enough to come back in. At a few pedestrians the numpy passes that find this out cost more than
the physics. This kernel does it in one pass, with numpy's results to the last bit: it decides a
distance test only where the squared distance is a relative 1e-9 clear of the threshold (far
beyond any rounding of ``np.abs``, whose last bit depends on the CPU numpy runs on) and otherwise
leaves the step to numpy. It lists those who arrived, whom the caller walks on through their
goals in numpy (that arithmetic is numpy's own), and those due back in: coming back draws random
entry points, so it stays in Python too. ``tests/crowd`` checks both paths against each other.

:func:`load_events_kernel` returns None without numba; the caller then runs the numpy passes.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from crowdnav_geo.compiled import compile_kernel

#: The kernel's answers: the update is done (those due back are listed); arrivals were found and
#: listed, nothing changed (the caller walks them through their goals in numpy and calls again);
#: the numpy passes must run (nothing changed).
DONE, ARRIVALS, NOT_HANDLED = 0, 1, -1
#: Relative margin of the squared distances within which the kernel does not decide a test.
SLACK = 1e-9


def _events(
    goals: np.ndarray,
    positions: np.ndarray,
    present: np.ndarray,
    passing: np.ndarray,
    left_at: np.ndarray,
    desired_speeds: np.ndarray,
    parked: np.ndarray,
    scalars: np.ndarray,
    reenters: bool,
    exit_region: np.ndarray,
    listed: np.ndarray,
    counts: np.ndarray,
) -> int:
    """Arrivals, then departures of one update (in place); list who arrived or is due back.

    Args:
        goals: complex ``[H]`` m (those who leave are parked).
        positions: complex ``[H]`` m.
        present: ``bool [H]``.
        passing: ``bool [H]``: walking through their goal, on their way out.
        left_at: ``[H]`` s at which the absent ones left.
        desired_speeds: ``[H]`` m/s (0 for those who leave).
        parked: complex ``[H]`` m, where the absent ones wait.
        scalars: ``[3]``: time [s], goal tolerance [m] and the away time less 1e-9 [s].
        reenters: Whether pedestrians walk out and come back.
        exit_region: ``[4]``: a flag (1: known), then the radius, half-width and half-height [m]
            of :meth:`~crowdnav_geo.crowd.scenarios.Scenario.exit_region`.
        listed: ``int64 [H]``: written with indices (ascending): of those due back, or of those
            who arrived.
        counts: ``int64 [1]``: written with the number of indices in ``listed``.

    Returns:
        :data:`DONE` (``listed``: those due back); :data:`ARRIVALS` (nothing changed;
        ``listed``: those who arrived), if pedestrians walk out and come back; or
        :data:`NOT_HANDLED` (nothing changed) where the numpy passes must run: an arrival of
        pedestrians who do not walk out, a distance too close to its threshold to decide here,
        or a scene whose exit test the kernel does not know.
    """
    time, tolerance, due_after = scalars[0], scalars[1], scalars[2]
    n = goals.shape[0]
    reach_sq = tolerance * tolerance * (1.0 + SLACK)  # beyond this, certainly not arrived
    arrived_sq = tolerance * tolerance * (1.0 - SLACK)  # within this, certainly arrived
    arrivals = 0
    for i in range(n):
        if present[i] and not passing[i]:
            d = goals[i] - positions[i]
            d_sq = d.real * d.real + d.imag * d.imag
            if d_sq < arrived_sq:
                listed[arrivals] = i
                arrivals += 1
            elif d_sq < reach_sq:
                return NOT_HANDLED  # on the tolerance circle, to within rounding
    counts[0] = 0
    if arrivals:
        counts[0] = arrivals
        return ARRIVALS if reenters else NOT_HANDLED
    if not reenters:
        return DONE
    known = exit_region[0] > 0.0
    radius, half_x, half_y = exit_region[1], exit_region[2], exit_region[3]
    inside_sq = radius * radius * (1.0 - SLACK)  # within this, certainly inside the circle
    outside_sq = radius * radius * (1.0 + SLACK)  # beyond this, certainly outside
    for i in range(n):  # decide every exit test first: nothing changes if one is undecided
        if not passing[i]:
            continue
        if not known:
            return NOT_HANDLED
        p = positions[i]
        r_sq = p.real * p.real + p.imag * p.imag
        beyond = abs(p.real) > half_x or abs(p.imag) > half_y
        if not beyond and inside_sq <= r_sq <= outside_sq:
            return NOT_HANDLED  # on the circle, to within rounding
    for i in range(n):
        if not passing[i]:
            continue
        p = positions[i]
        beyond = abs(p.real) > half_x or abs(p.imag) > half_y
        if beyond or p.real * p.real + p.imag * p.imag > outside_sq:
            present[i] = False
            passing[i] = False
            left_at[i] = time
            desired_speeds[i] = 0.0
            goals[i] = parked[i]
    due = 0
    for i in range(n):
        if not present[i] and time - left_at[i] >= due_after:
            listed[due] = i
            due += 1
    counts[0] = due
    return DONE


def _warm_up(kernel: Callable[..., Any]) -> None:
    one = np.zeros(1, dtype=np.complex128)
    flags = np.zeros(1, dtype=np.bool_)
    region = np.array([1.0, 1.0, np.inf, np.inf])
    kernel(
        one, one, flags, flags, np.zeros(1), np.zeros(1), one, np.zeros(3), True, region,
        np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64),
    )  # fmt: skip


@cache
def load_events_kernel() -> Callable[..., int] | None:
    """The compiled :func:`_events` (compiled on first use, cached on disk); None without numba."""
    return compile_kernel(_events, "departures and returns", warm_up=_warm_up)
