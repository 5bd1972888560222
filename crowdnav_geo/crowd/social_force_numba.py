"""The social-force kernel compiled with numba (optional: ``pip install crowdnav-geo[fast]``).

It computes exactly the formulas of :mod:`crowdnav_geo.crowd.social_force` (the numpy reference)
in one compiled pass over the pairs, which removes numpy's per-call overhead that dominates small
crowds. :func:`load_kernel` returns None when numba is not installed; the caller then uses numpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from crowdnav_geo.compiled import compile_kernel

# Layout of the ``params`` vector passed to the kernel.
P_INV_TAU, P_STRENGTH, P_INV_RANGE, P_STEP_TIME, P_COS_FOV, P_OUT_OF_VIEW = range(6)
P_WALL_STRENGTH, P_WALL_INV_RANGE, P_WALL_THICKNESS, P_HORIZON, P_CUTOFF = range(6, 11)
P_FORCE_SCALE = 11
P_TTC_STRENGTH, P_TTC_INV_TIME, P_TTC_HORIZON, P_TTC_MAX, P_TURN_RATE = range(12, 17)
P_ARRIVAL_INV = 17  # [1/m] 1 / slow-down distance at the goal; 0: no slow-down
NUM_PARAMS = 18
#: [m/s] below this speed the turn-rate limit acts as at this speed, so standing people can step
#: aside (slowly) in any direction
TURN_MIN_SPEED = 0.5


def _kernel(
    positions: np.ndarray,
    velocities: np.ndarray,
    targets: np.ndarray,
    speeds: np.ndarray,
    goals: np.ndarray,
    max_speeds: np.ndarray,
    sources: np.ndarray,
    source_velocities: np.ndarray,
    source_strength: np.ndarray,
    contact: np.ndarray,
    bodies: np.ndarray,
    valid: np.ndarray,
    wall_start: np.ndarray,
    wall_along: np.ndarray,
    wall_len_sq: np.ndarray,
    params: np.ndarray,
    out: np.ndarray,
) -> None:
    """Accelerations into ``out`` (complex ``[N]``); arguments as in ``SocialForceModel``.

    With ``params[P_HORIZON] > 0`` it writes instead the velocity after that horizon, capped at
    ``max_speeds`` and turn-rate limited; with ``params[P_FORCE_SCALE] > 0`` as well, the force
    ``scale * (v_capped - v)`` [N] (scale = mass / horizon) that reaches it. With
    ``params[P_ARRIVAL_INV] > 0`` each desired speed is scaled by
    ``min(|goal - x| * params[P_ARRIVAL_INV], 1)`` first (slowing down to stand at the goal).
    """
    inv_tau, strength, inv_range = params[0], params[1], params[2]
    step_time, cos_fov, out_of_view = params[3], params[4], params[5]
    wall_strength, wall_inv_range, wall_thickness = params[6], params[7], params[8]
    horizon, cutoff, force_scale = params[9], params[10], params[11]
    ttc_strength, ttc_inv_time, ttc_horizon = params[12], params[13], params[14]
    ttc_max, turn_rate, arrival_inv = params[15], params[16], params[17]
    # Per-source terms, computed once per call instead of once per pair (the same operations,
    # so the same values): position, velocity, its step s, |s|^2, the squared reach |s| + cutoff
    # of the cut-off test and the squared body radius of the time-to-collision test.
    count = sources.shape[0]
    src_x, src_y = np.empty(count), np.empty(count)
    src_vx, src_vy = np.empty(count), np.empty(count)
    step_x, step_y, step_sq = np.empty(count), np.empty(count), np.empty(count)
    reach_sq, body_sq = np.empty(count), np.empty(count)
    for b in range(count):
        src_x[b], src_y[b] = sources[b].real, sources[b].imag
        src_vx[b], src_vy[b] = source_velocities[b].real, source_velocities[b].imag
        sx, sy = src_vx[b] * step_time, src_vy[b] * step_time
        step_x[b], step_y[b] = sx, sy
        step_sq[b] = sx * sx + sy * sy
        reach = math.sqrt(step_sq[b]) + cutoff
        reach_sq[b] = reach * reach
        body_sq[b] = bodies[b] * bodies[b]
    for a in range(positions.shape[0]):
        px, py = positions[a].real, positions[a].imag
        tx, ty = targets[a].real - px, targets[a].imag - py
        norm = max(math.sqrt(tx * tx + ty * ty), 1e-9)
        ex, ey = tx / norm, ty / norm
        vx, vy = velocities[a].real, velocities[a].imag
        want = speeds[a]
        if arrival_inv > 0.0:  # |goal - x| here may differ from numpy's complex abs in the last bit
            want *= min(abs(goals[a] - positions[a]) * arrival_inv, 1.0)
        ax = (want * ex - vx) * inv_tau
        ay = (want * ey - vy) * inv_tau
        kx, ky = 0.0, 0.0  # anticipatory (time-to-collision) acceleration
        for b in range(count):
            if not valid[a, b]:
                continue
            if ttc_strength > 0.0:
                wx, wy = src_x[b] - px, src_y[b] - py
                ux, uy = vx - src_vx[b], vy - src_vy[b]
                qa = ux * ux + uy * uy
                qb = wx * ux + wy * uy
                qc = wx * wx + wy * wy - body_sq[b]
                disc = qb * qb - qa * qc
                if qc > 0.0 and qb > 0.0 and disc > 0.0 and qa > 1e-9:
                    root = math.sqrt(disc)
                    ttc = qc / (qb + root)
                    if ttc < ttc_horizon:
                        grad = ttc_strength * source_strength[b] * math.exp(-ttc * ttc_inv_time)
                        grad *= (2.0 / ttc + ttc_inv_time) / (ttc * root)
                        kx += grad * (ttc * ux - wx)
                        ky += grad * (ttc * uy - wy)
            rx, ry = px - src_x[b], py - src_y[b]
            d1_sq = rx * rx + ry * ry
            if d1_sq > reach_sq[b]:
                continue
            sx, sy, s_sq = step_x[b], step_y[b], step_sq[b]
            d1 = math.sqrt(d1_sq)
            if contact[b] > 0.0:  # measure the potential on the gap between body surfaces
                gap = max(d1 - contact[b], 0.01)
                shrink = gap / max(d1, 1e-12)
                rx, ry, d1 = rx * shrink, ry * shrink, gap
            qx, qy = rx - sx, ry - sy
            d2 = math.sqrt(qx * qx + qy * qy)
            total = d1 + d2
            two_b = math.sqrt(max(total * total - s_sq, 4e-6))
            magnitude = strength * source_strength[b] * math.exp(-0.5 * two_b * inv_range)
            magnitude *= total / two_b
            inv1, inv2 = 1.0 / max(d1, 1e-12), 1.0 / max(d2, 1e-12)
            fx = (rx * inv1 + qx * inv2) * magnitude
            fy = (ry * inv1 + qy * inv2) * magnitude
            if ex * rx + ey * ry > -cos_fov * d1:  # the other is outside the field of view
                fx *= out_of_view
                fy *= out_of_view
            ax += fx
            ay += fy
        knorm = math.sqrt(kx * kx + ky * ky)
        if knorm > ttc_max:
            kx *= ttc_max / knorm
            ky *= ttc_max / knorm
        ax += kx
        ay += ky
        for w in range(wall_start.shape[0]):
            rx, ry = px - wall_start[w].real, py - wall_start[w].imag
            lx, ly = wall_along[w].real, wall_along[w].imag
            t = min(max((rx * lx + ry * ly) / wall_len_sq[w], 0.0), 1.0)
            wx, wy = rx - t * lx, ry - t * ly
            dist = max(math.sqrt(wx * wx + wy * wy), 1e-6)
            magnitude = wall_strength * math.exp(-(dist - wall_thickness) * wall_inv_range) / dist
            ax += magnitude * wx
            ay += magnitude * wy
        if horizon > 0.0:
            wx = vx + ax * horizon
            wy = vy + ay * horizon
            speed = math.sqrt(wx * wx + wy * wy)
            if speed > max_speeds[a]:
                scale = max_speeds[a] / speed
                wx *= scale
                wy *= scale
            speed = math.sqrt(vx * vx + vy * vy)
            if turn_rate > 0.0 and speed > 1e-6:
                # split the change of velocity along and across the current heading
                hx, hy = vx / speed, vy / speed
                along = (wx - vx) * hx + (wy - vy) * hy
                across = (wy - vy) * hx - (wx - vx) * hy
                cap = turn_rate * max(speed, TURN_MIN_SPEED) * horizon
                across = min(max(across, -cap), cap)
                wx = vx + along * hx - across * hy
                wy = vy + along * hy + across * hx
            if force_scale > 0.0:
                out[a] = complex((wx - vx) * force_scale, (wy - vy) * force_scale)
            else:
                out[a] = complex(wx, wy)
        else:
            out[a] = complex(ax, ay)


def _warm_up(compiled: Callable[..., Any]) -> None:
    one, ones, pair = np.zeros(1, np.complex128), np.ones(1), np.zeros((1, 1), bool)
    # positions velocities targets speeds goals max_speeds sources source_vel strength contact
    # bodies valid wall_start wall_along wall_len_sq params out
    args = (one, one, one, ones, one, ones, one, one, ones, ones, ones, pair, one, one, ones)
    compiled(*args, np.zeros(NUM_PARAMS), np.zeros(1, np.complex128))


@cache
def load_kernel() -> Callable[..., Any] | None:
    """The compiled kernel (compiled once, cached on disk by numba), or None without numba."""
    return compile_kernel(_kernel, "social-force kernel", warm_up=_warm_up)
