"""Helbing & Molnár (1995) social force, vectorised over all pairs with numpy.

Positions and velocities are complex numbers (``x + 1j y``): one complex array op replaces two real
ones, which matters at 5 pedestrians where numpy's per-call overhead dominates.

For pedestrian ``a`` the acceleration is (HM95 eqs. 2-8, mass-normalised)::

    f_a = (v0_a e_a - v_a) / tau                          goal force, e_a towards the goal
        + sum_b w(e_a, f_ab) f_ab                          repulsion from pedestrians and robots
        + sum_W U0 / R exp(-d_aW / R) n_aW                 repulsion from walls

with the elliptical potential ``V(b) = V0 exp(-b / sigma)`` whose semi-minor axis ``b`` satisfies
``2 b = sqrt((|r| + |r - s|)^2 - |s|^2)``, ``r = x_a - x_b`` and ``s = v_b Delta t`` the other's
step, so people keep more room in front of someone walking than behind. ``f_ab = -grad_r V(b)`` is
computed analytically. The anisotropic weight ``w`` is 1 when ``b`` is inside the field of view
``2 phi`` of ``a``'s desired direction and ``c`` otherwise (judged by the direction to ``b``,
which for a standing ``b`` is exactly the direction of ``-f_ab``). Speeds are capped at ``v_max``.
With ``use_body_radii`` (default) ``|r|`` is replaced by the gap between the two bodies' surfaces
(HM95 treat people as points; with 0.3 m bodies that let them walk into each other).

All pairs are evaluated at once: with numpy over ``[N, M]`` arrays (the reference), or in one
compiled pass with numba (:mod:`~crowdnav_geo.crowd.social_force_numba`). Pairs farther apart than
``|s| + interaction_cutoff`` are skipped (their force is below 5e-5 V0/sigma), which keeps 200
pedestrians well under a millisecond per evaluation without a neighbour grid.
"""

from __future__ import annotations

import math

import numpy as np

from crowdnav_geo.crowd.config import SocialForceConfig
from crowdnav_geo.crowd.social_force_numba import (
    NUM_PARAMS,
    P_ARRIVAL_INV,
    P_COS_FOV,
    P_CUTOFF,
    P_FORCE_SCALE,
    P_HORIZON,
    P_INV_RANGE,
    P_INV_TAU,
    P_OUT_OF_VIEW,
    P_STEP_TIME,
    P_STRENGTH,
    P_TTC_HORIZON,
    P_TTC_INV_TIME,
    P_TTC_MAX,
    P_TTC_STRENGTH,
    P_TURN_RATE,
    P_WALL_INV_RANGE,
    P_WALL_STRENGTH,
    P_WALL_THICKNESS,
    TURN_MIN_SPEED,
    load_kernel,
)
from crowdnav_geo.errors import ConfigError
from crowdnav_geo.sim.world import WALL_THICKNESS_M

_FAR_M = 1.0e3  # [m] distance added to masked pairs so that their potential underflows to 0


class SocialForceModel:
    """Accelerations of a crowd under the social-force model.

    Args:
        config: Model constants (:class:`SocialForceConfig`); ``config.backend`` picks the numpy
            reference or the numba kernel (``"auto"``: numba when installed).
        walls: Wall segments ``float [S, 2, 2]`` m (polygon edges included).
        human_radius: Body radius [m] of the pedestrians, used when ``config.use_body_radii``.

    Raises:
        ConfigError: ``backend="numba"`` without numba installed.
    """

    def __init__(
        self, config: SocialForceConfig, walls: np.ndarray, human_radius: float = 0.3
    ) -> None:
        self.config = config
        self.kernel = None if config.backend == "numpy" else load_kernel()
        if config.backend == "numba" and self.kernel is None:
            raise ConfigError(
                "social_force.backend='numba' needs numba: pip install 'crowdnav-geo[fast]'"
            )
        self.backend = "numpy" if self.kernel is None else "numba"
        self.tau = config.relaxation_time
        self.strength = config.pedestrian_strength / config.pedestrian_range  # [m/s^2]
        self.inv_range = 1.0 / config.pedestrian_range  # [1/m]
        self.cos_fov = math.cos(math.radians(config.field_of_view / 2.0))
        self.out_of_view = config.out_of_view_factor
        walls = np.asarray(walls, dtype=np.float64).reshape(-1, 2, 2)
        self.wall_start = walls[:, 0, 0] + 1j * walls[:, 0, 1]  # complex [S]
        self.wall_along = (walls[:, 1, 0] + 1j * walls[:, 1, 1]) - self.wall_start
        self.wall_len_sq = np.maximum(np.abs(self.wall_along) ** 2, 1e-12)
        self.wall_strength = config.wall_strength / config.wall_range  # [m/s^2]
        self.wall_inv_range = 1.0 / config.wall_range
        params = np.zeros(NUM_PARAMS)
        params[P_INV_TAU] = 1.0 / self.tau
        params[P_STRENGTH] = 0.5 * self.strength
        params[P_INV_RANGE] = self.inv_range
        params[P_STEP_TIME] = config.step_time
        params[P_COS_FOV] = self.cos_fov
        params[P_OUT_OF_VIEW] = self.out_of_view
        params[P_WALL_STRENGTH] = self.wall_strength
        params[P_WALL_INV_RANGE] = self.wall_inv_range
        self.human_radius = human_radius if config.use_body_radii else 0.0
        # Walls act on the distance from the pedestrian's centre to the wall surface, as in HM95:
        # measured from the body surface instead, a 1.2 m door would repel more than the goal pulls.
        self.wall_offset = WALL_THICKNESS_M
        params[P_WALL_THICKNESS] = self.wall_offset
        params[P_CUTOFF] = config.interaction_cutoff
        params[P_TTC_STRENGTH] = config.anticipation_strength
        params[P_TTC_INV_TIME] = 1.0 / config.anticipation_time
        params[P_TTC_HORIZON] = config.anticipation_horizon
        params[P_TTC_MAX] = config.anticipation_max
        params[P_TURN_RATE] = math.radians(config.max_turn_rate)
        self._params = params
        self._body_radius = human_radius
        self._valid = np.zeros((0, 0), dtype=bool)
        self._padding = np.zeros((0, 0))
        self._contact = np.zeros(0)
        self._bodies = np.zeros(0)

    def set_pairs(self, valid: np.ndarray, source_radii: np.ndarray | None = None) -> None:
        """Which pairs interact and how large the sources are.

        Args:
            valid: ``bool [N, M]`` (False: self pairs, absent or invisible agents).
            source_radii: ``[M]`` m body radii of the sources (default: pedestrians' radius).
        """
        self._valid = np.ascontiguousarray(valid, dtype=bool)
        self._padding = np.where(self._valid, 0.0, _FAR_M)
        radii = np.full(valid.shape[1], self.human_radius) if source_radii is None else source_radii
        self._contact = (
            np.asarray(radii, np.float64) + self.human_radius
            if self.config.use_body_radii
            else np.zeros(valid.shape[1])
        )
        # anticipation predicts when the bodies would touch, so it always uses their radii
        own = self._body_radius
        body_radii = np.full(valid.shape[1], own) if source_radii is None else source_radii
        self._bodies = np.asarray(body_radii, np.float64) + own

    def accelerations(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        targets: np.ndarray,
        desired_speeds: np.ndarray,
        sources: np.ndarray,
        source_velocities: np.ndarray,
        source_strength: np.ndarray,
    ) -> np.ndarray:
        """Social-force acceleration of every pedestrian.

        Args:
            positions: complex ``[N]`` m.
            velocities: complex ``[N]`` m/s.
            targets: complex ``[N]`` m, the point each one walks towards.
            desired_speeds: ``[N]`` m/s (0 for a pedestrian that stands).
            sources: complex ``[M]`` m, agents that repel (the pedestrians first, then robots).
            source_velocities: complex ``[M]`` m/s.
            source_strength: ``[M]`` factor on V0 of each source.

        Returns:
            complex ``[N]`` accelerations [m/s^2]; pairs are those of :meth:`set_pairs`.
        """
        if self.kernel is not None:
            return self._run_kernel(
                positions,
                velocities,
                targets,
                desired_speeds,
                desired_speeds,
                sources,
                source_velocities,
                source_strength,
                0.0,
            )
        padding = self._padding
        to_target = targets - positions
        distance = np.abs(to_target)
        direction = to_target / np.maximum(distance, 1e-9)
        acc = (desired_speeds * direction - velocities) * (1.0 / self.tau)

        rel = positions[:, None] - sources  # r = x_a - x_b, [N, M]
        step = source_velocities * self.config.step_time  # s = v_b dt, [M]
        d1 = np.abs(rel)
        reach = np.abs(step) + self.config.interaction_cutoff
        # Pairs beyond |s| + cutoff are switched off like absent ones (the kernel skips them).
        padding = np.where(d1 > reach, _FAR_M, padding)
        if self.config.use_body_radii:  # the potential acts on the gap between body surfaces
            gap = np.maximum(d1 - self._contact, 0.01)
            rel = rel * (gap / np.maximum(d1, 1e-12))
            d1 = gap
        rel_ahead = rel - step
        d1 += padding
        d2 = np.abs(rel_ahead)
        d2 += padding
        total = d1 + d2
        b_sq = total * total
        b_sq -= step.real * step.real + step.imag * step.imag
        np.maximum(b_sq, 4e-6, out=b_sq)
        b = np.sqrt(b_sq)  # = 2 b
        # |grad_r b| factor: (|r| + |r - s|) / (4 b) = total / (2 * (2 b)).
        magnitude = np.exp(b * (-0.5 * self.inv_range))
        magnitude *= total
        magnitude /= b
        magnitude *= source_strength * (0.5 * self.strength)
        force = rel / d1
        force += rel_ahead / d2
        force *= magnitude
        # Full weight when the other is inside the field of view: e_a . (x_b - x_a) >= |r| cos(phi).
        behind = (direction.conj()[:, None] * rel).real  # e_a . (x_a - x_b)
        weight = np.where(behind <= -self.cos_fov * d1, 1.0, self.out_of_view)
        force *= weight
        acc += force.sum(axis=1)
        if self.config.anticipation_strength > 0.0:
            acc += self.anticipation(
                positions, velocities, sources, source_velocities, source_strength
            )

        if len(self.wall_start):
            acc = acc + self.wall_accelerations(positions)
        return np.asarray(acc)

    def velocities_after(
        self,
        horizon: float,
        positions: np.ndarray,
        velocities: np.ndarray,
        targets: np.ndarray,
        desired_speeds: np.ndarray,
        max_speeds: np.ndarray,
        sources: np.ndarray,
        source_velocities: np.ndarray,
        source_strength: np.ndarray,
        force_scale: float = 0.0,
        out: np.ndarray | None = None,
        goals: np.ndarray | None = None,
        slowdown_distance: float = 0.0,
    ) -> np.ndarray:
        """Velocity ``complex [N]`` m/s after ``horizon`` s of constant social force, speed-capped.

        Arguments as in :meth:`accelerations`, plus ``max_speeds [N]`` m/s. With ``force_scale``
        (mass / horizon, kg/s) it returns instead the force [N] that reaches that velocity; ``out``
        (complex ``[N]``) receives the result if given. With ``goals`` (complex ``[N]`` m) and
        ``slowdown_distance > 0`` (m), each desired speed is first scaled by
        ``min(|goal - x| / slowdown_distance, 1)``: pedestrians slow down to stand at their goal.
        """
        arrival_inv = 1.0 / slowdown_distance if goals is not None and slowdown_distance else 0.0
        if self.kernel is not None:
            return self._run_kernel(
                positions,
                velocities,
                targets,
                desired_speeds,
                max_speeds,
                sources,
                source_velocities,
                source_strength,
                horizon,
                force_scale,
                out,
                goals,
                arrival_inv,
            )
        if arrival_inv > 0.0:
            assert goals is not None
            desired_speeds = arrival_speeds(desired_speeds, goals, positions, arrival_inv)
        acc = self.accelerations(
            positions,
            velocities,
            targets,
            desired_speeds,
            sources,
            source_velocities,
            source_strength,
        )
        result = cap_speed(velocities + acc * horizon, max_speeds)
        if self.config.max_turn_rate > 0.0:
            result = limit_turn(velocities, result, self._params[P_TURN_RATE] * horizon)
        if force_scale > 0.0:
            result = (result - velocities) * force_scale
        if out is None:
            return result
        out[:] = result
        return out

    def _run_kernel(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        targets: np.ndarray,
        desired_speeds: np.ndarray,
        max_speeds: np.ndarray,
        sources: np.ndarray,
        source_velocities: np.ndarray,
        source_strength: np.ndarray,
        horizon: float,
        force_scale: float = 0.0,
        out: np.ndarray | None = None,
        goals: np.ndarray | None = None,
        arrival_inv: float = 0.0,
    ) -> np.ndarray:
        assert self.kernel is not None
        if out is None:
            out = np.empty(len(positions), dtype=np.complex128)
        args = self.kernel_args(
            targets, desired_speeds, max_speeds, source_strength, horizon, force_scale, goals,
            arrival_inv,
        )  # fmt: skip
        self.call_kernel(args, positions, velocities, sources, source_velocities, out)
        return out

    def call_kernel(
        self,
        args: tuple[np.ndarray, ...],
        positions: np.ndarray,
        velocities: np.ndarray,
        sources: np.ndarray,
        source_velocities: np.ndarray,
        out: np.ndarray,
    ) -> None:
        """Run the compiled kernel on :meth:`kernel_args`' ``args`` for these agents into ``out``.

        Args:
            args: :meth:`kernel_args`.
            positions: complex ``[N]`` m of the pedestrians driven.
            velocities: complex ``[N]`` m/s of the same.
            sources: complex ``[M]`` m of every agent that exerts a force (robots first).
            source_velocities: complex ``[M]`` m/s of the same.
            out: complex ``[N]``, written in place.
        """
        assert self.kernel is not None
        self.kernel(positions, velocities, *args[:4], sources, source_velocities, *args[4:], out)

    def kernel_args(
        self,
        targets: np.ndarray,
        desired_speeds: np.ndarray,
        max_speeds: np.ndarray,
        source_strength: np.ndarray,
        horizon: float,
        force_scale: float,
        goals: np.ndarray | None,
        arrival_inv: float,
    ) -> tuple[np.ndarray, ...]:
        """The compiled kernel's arguments other than the positions, velocities and ``out``.

        In the kernel's order: ``targets, speeds, goals, max_speeds`` (the sources and their
        velocities come next), then ``source_strength`` and the model's fixed arrays and
        parameters, which record ``horizon``, ``force_scale`` and ``arrival_inv`` (arguments as
        in :meth:`velocities_after`).
        """
        params = self._params
        params[P_HORIZON] = horizon
        params[P_FORCE_SCALE] = force_scale
        params[P_ARRIVAL_INV] = arrival_inv
        return (
            targets,
            desired_speeds,
            targets if goals is None else goals,
            max_speeds,
            source_strength,
            self._contact,
            self._bodies,
            self._valid,
            self.wall_start,
            self.wall_along,
            self.wall_len_sq,
            params,
        )

    def anticipation(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        sources: np.ndarray,
        source_velocities: np.ndarray,
        source_strength: np.ndarray,
    ) -> np.ndarray:
        """Anticipatory acceleration ``complex [N]`` m/s^2 from each pair's time to collision.

        For ``w = x_b - x_a`` and ``u = v_a - v_b`` the bodies touch first after ``tau``, the
        smaller root of ``|w - u tau| = r_a + r_b``. The acceleration is ``-grad_u E`` with
        ``E = k tau^-2 exp(-tau / tau0)``, ``k`` scaled by the source's strength::

            k exp(-tau / tau0) (2 / tau + 1 / tau0) (tau u - w) / (tau sqrt(d)),

        ``d = (w.u)^2 - |u|^2 (|w|^2 - (r_a + r_b)^2)``, for pairs that approach, do not touch yet
        and would touch within ``anticipation_horizon``; the sum is capped at
        ``anticipation_max``. Arguments as in :meth:`accelerations`.
        """
        cfg = self.config
        w = sources[None, :] - positions[:, None]  # [N, M]
        u = velocities[:, None] - source_velocities[None, :]
        qa = u.real * u.real + u.imag * u.imag
        qb = w.real * u.real + w.imag * u.imag
        qc = w.real * w.real + w.imag * w.imag - self._bodies * self._bodies
        disc = qb * qb - qa * qc
        near = self._valid & (qc > 0.0) & (qb > 0.0) & (disc > 0.0) & (qa > 1e-9)
        root = np.sqrt(np.where(near, disc, 1.0))
        ttc = np.where(near, qc, 1.0) / (np.where(near, qb, 1.0) + root)
        near &= ttc < cfg.anticipation_horizon
        inv_time = self._params[P_TTC_INV_TIME]
        grad = (cfg.anticipation_strength * source_strength) * np.exp(-ttc * inv_time)
        grad *= (2.0 / ttc + inv_time) / (ttc * root)
        total = np.where(near, grad * (ttc * u - w), 0.0).sum(axis=1)
        return np.asarray(cap_speed(total, np.full(len(total), cfg.anticipation_max)))

    def wall_accelerations(self, positions: np.ndarray) -> np.ndarray:
        """Repulsion ``complex [N]`` m/s^2 from every wall segment (HM95 eq. 6, exponential)."""
        rel = positions[:, None] - self.wall_start[None, :]
        t = (rel.real * self.wall_along.real + rel.imag * self.wall_along.imag) / self.wall_len_sq
        away = rel - np.clip(t, 0.0, 1.0) * self.wall_along
        dist = np.maximum(np.abs(away), 1e-6)
        magnitude = self.wall_strength * np.exp(-(dist - self.wall_offset) * self.wall_inv_range)
        return np.asarray((magnitude * away / dist).sum(axis=1))


def limit_turn(velocities: np.ndarray, targets: np.ndarray, max_turn: float) -> np.ndarray:
    """Targets ``complex [N]`` m/s whose change across each current heading is capped.

    The component of ``targets - velocities`` perpendicular to ``velocities`` is clipped to
    ``max_turn * max(|v|, TURN_MIN_SPEED)`` (``max_turn`` = turn rate x horizon [rad]); the
    component along it (speeding up, braking) is kept. Standing pedestrians are not limited.
    """
    speed = np.abs(velocities)
    moving = speed > 1e-6
    heading = np.where(moving, velocities / np.where(moving, speed, 1.0), 0.0)
    change = (targets - velocities) * heading.conj()  # along + 1j * across
    cap = max_turn * np.maximum(speed, TURN_MIN_SPEED)
    limited = velocities + (change.real + 1j * np.clip(change.imag, -cap, cap)) * heading
    return np.asarray(np.where(moving, limited, targets))


def arrival_speeds(
    desired_speeds: np.ndarray, goals: np.ndarray, positions: np.ndarray, inverse_distance: float
) -> np.ndarray:
    """Desired speeds ``[N]`` m/s scaled by ``min(|goal - x| * inverse_distance, 1)``.

    Pedestrians slow down linearly within ``1 / inverse_distance`` m of their goal (complex
    ``goals`` and ``positions`` ``[N]`` m) to stand there; the kernel computes the same in place.
    """
    closeness = np.abs(goals - positions) * inverse_distance
    return np.asarray(desired_speeds * np.minimum(closeness, 1.0))


def cap_speed(velocities: np.ndarray, max_speeds: np.ndarray) -> np.ndarray:
    """Scale complex velocities ``[N]`` m/s down to at most ``max_speeds [N]`` m/s."""
    speed = np.abs(velocities)
    return np.asarray(velocities * np.minimum(1.0, max_speeds / np.maximum(speed, 1e-12)))
