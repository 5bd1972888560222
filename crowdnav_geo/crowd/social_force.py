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
"""

from __future__ import annotations

import math

import numpy as np

from crowdnav_geo.crowd.config import SocialForceConfig
from crowdnav_geo.sim.world import WALL_THICKNESS_M

_FAR_M = 1.0e3  # [m] distance added to masked pairs so that their potential underflows to 0


class SocialForceModel:
    """Accelerations of a crowd under the social-force model.

    Args:
        config: Model constants (:class:`SocialForceConfig`).
        walls: Wall segments ``float [S, 2, 2]`` m (polygon edges included).
    """

    def __init__(self, config: SocialForceConfig, walls: np.ndarray) -> None:
        self.config = config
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

    def pair_padding(
        self, active: np.ndarray, sources_active: np.ndarray, self_pairs: int
    ) -> np.ndarray:
        """Distance padding ``[N, M]`` m that switches pairs off (self pairs and absent agents).

        Args:
            active: ``bool [N]`` pedestrians that feel forces.
            sources_active: ``bool [M]`` agents that exert them (pedestrians first, then robots).
            self_pairs: The first ``self_pairs`` sources are the pedestrians themselves.
        """
        valid = active[:, None] & sources_active[None, :]
        n = min(len(active), self_pairs)
        valid[np.arange(n), np.arange(n)] = False
        return np.where(valid, 0.0, _FAR_M)

    def accelerations(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        targets: np.ndarray,
        desired_speeds: np.ndarray,
        sources: np.ndarray,
        source_velocities: np.ndarray,
        source_strength: np.ndarray,
        padding: np.ndarray,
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
            padding: ``[N, M]`` m from :meth:`pair_padding`.

        Returns:
            complex ``[N]`` accelerations [m/s^2].
        """
        to_target = targets - positions
        distance = np.abs(to_target)
        direction = to_target / np.maximum(distance, 1e-9)
        acc = (desired_speeds * direction - velocities) * (1.0 / self.tau)

        rel = positions[:, None] - sources  # r = x_a - x_b, [N, M]
        step = source_velocities * self.config.step_time  # s = v_b dt, [M]
        rel_ahead = rel - step
        d1 = np.abs(rel)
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

        if len(self.wall_start):
            acc = acc + self.wall_accelerations(positions)
        return np.asarray(acc)

    def wall_accelerations(self, positions: np.ndarray) -> np.ndarray:
        """Repulsion ``complex [N]`` m/s^2 from every wall segment (HM95 eq. 6, exponential)."""
        rel = positions[:, None] - self.wall_start[None, :]
        t = (rel.real * self.wall_along.real + rel.imag * self.wall_along.imag) / self.wall_len_sq
        away = rel - np.clip(t, 0.0, 1.0) * self.wall_along
        dist = np.maximum(np.abs(away), 1e-6)
        magnitude = self.wall_strength * np.exp(-(dist - WALL_THICKNESS_M) * self.wall_inv_range)
        return np.asarray((magnitude * away / dist).sum(axis=1))


def cap_speed(velocities: np.ndarray, max_speeds: np.ndarray) -> np.ndarray:
    """Scale complex velocities ``[N]`` m/s down to at most ``max_speeds [N]`` m/s."""
    speed = np.abs(velocities)
    return np.asarray(velocities * np.minimum(1.0, max_speeds / np.maximum(speed, 1e-12)))
