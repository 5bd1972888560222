"""Sampling-based model-predictive control against the forecast's distribution, not only its mean.

Each step the planner scores a set of velocity *sequences* over a horizon of
``horizon_frames`` forecaster frames (0.4 s each; 3.2 s by default). A sequence holds ``knots``
velocities, each kept for an equal share of the horizon. The set is the constant-velocity fan of
:class:`~crowdnav_geo.policies.predictive_planner.PredictivePlanner` (stop, 16 headings x 4
speeds, straight to the goal) plus ``num_samples`` Gaussian perturbations of the previous step's
best sequence (the warm start; :meth:`MpcPlanner.reset` clears it).

Pedestrians are not points: at every check time (``substeps`` per frame) each human's position is
drawn ``forecast_samples`` times from the forecast's bivariate Gaussian (mean, sigma_x, sigma_y,
rho), with the same standard-normal draws every step (common random numbers keep the choice
stable). The collision probability of a sequence at a check time is
``1 - prod_h (1 - P_h)``, ``P_h`` the fraction of human h's draws whose disc overlaps the robot's;
the comfort term is the expected depth ``E[max(0, r_robot + r_h + comfort_distance - |p - x_h|)]``
over the same draws, summed over humans. The cost is::

    progress_weight * mean_t |goal - p_t| + collision_weight * sum_t gamma^frame(t) P_coll(t)
    + comfort_weight * sum_t gamma^frame(t) sum_h depth_h(t) + smoothness_weight * sum |dv|^2

with sums weighted by 1 / substeps. With ``intrusion_weight`` > 0 (off by default; on in the
registered ``mpc_intrusion``), the cost adds ``intrusion_weight * sum_t gamma^frame(t) sum_h max_l
max(0, r_robot + r_h + intrusion_margin - |p_t - mu_h(t + l)|)`` over the checks l up to
``intrusion_horizon`` (1.25 s) after t, on the forecast means mu: the robot keeps off where a human
will walk soon, which is what CrowdNav++'s intrusion ratio counts. Forecasts are refreshed every
0.4 s while the control step may be shorter (0.25 s in the CrowdNav protocols), so a forecast can
be up to one frame old when it is read: the planner re-anchors it, estimating from the human's
current position how far along the forecast path the human already is (at most ``max_lag`` s) and
shifting the path to start where the human is now. The near term comes mostly from the human's
current velocity (read every control step, where the forecast's last frame may be 0.4 s old): the
re-anchored forecast's weight ramps linearly from 0 now to 1 at ``velocity_blend`` seconds. On the
CrowdNav++ protocol with ``gnn``, validation seeds 30000-30199 (not the test set), success was
0.865 at 0 s, 0.910 at 0.8 s, 0.945 at 1.6 s and 0.970 at 3.2 s, the default (forecaster ``none``:
0.965; ``python benchmarks/mpc_sweep.py --param velocity_blend --values 0 0.8 1.6 3.2``). Humans
without a forecast (forecaster ``none``) are extrapolated at constant velocity with zero spread.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdnav_geo.envs.config import FORECAST_FRAME_PERIOD_S, PRED_FRAMES
from crowdnav_geo.envs.observation import point_segment_distance
from crowdnav_geo.policies.planners import Planner, build_config, present_humans, register_planner
from crowdnav_geo.policies.predictive_planner import (
    WALL_THICKNESS_M,
    PredictivePlanner,
    aim_at_waypoint,
)


@dataclass
class MpcPlannerConfig:
    """Horizon, sampling and cost weights of :class:`MpcPlanner`; distances in m, times in s."""

    horizon_frames: int = 8  # forecast frames planned over (0.4 s each)
    substeps: int = 2  # collision checks per frame
    knots: int = 4  # velocities per sequence, each held horizon / knots
    num_samples: int = 32  # perturbed copies of the previous best sequence
    noise: float = 0.15  # std of a perturbation, in units of the preferred speed
    forecast_samples: int = 12  # draws of each human's position per check time
    collision_weight: float = 60.0
    comfort_weight: float = 10.0
    comfort_distance: float = 0.3  # [m] desired clearance between the discs
    intrusion_weight: float = 0.0  # of standing where a forecast human is in the next seconds
    intrusion_horizon: float = 1.25  # [s] look-ahead of the intrusion term
    intrusion_margin: float = 0.0  # [m] added to the discs in the intrusion term
    progress_weight: float = 1.0
    smoothness_weight: float = 0.2
    discount: float = 0.9  # per frame
    max_lag: float = 0.8  # [s] largest forecast age the re-anchoring assumes
    velocity_blend: float = 3.2  # [s] forecast weight ramps 0 -> 1 over this (rest: current vel.)
    seed: int = 0  # of the perturbations and the forecast draws (re-drawn at reset)

    def __post_init__(self) -> None:
        if not 1 <= self.horizon_frames <= PRED_FRAMES:
            raise ValueError(f"horizon_frames must be in [1, {PRED_FRAMES}]")
        for name in ("substeps", "knots", "forecast_samples"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.num_samples < 0 or self.noise < 0.0:
            raise ValueError("num_samples and noise must be >= 0")
        if self.intrusion_weight < 0.0 or self.intrusion_horizon < 0.0:
            raise ValueError("intrusion_weight and intrusion_horizon must be >= 0")


@register_planner("mpc")
class MpcPlanner(Planner):
    """Sampling MPC scoring collision probability against forecast samples.

    Args:
        config: Horizon, sampling and weights.
        **overrides: Fields of :class:`MpcPlannerConfig` to change.

    Example:
        >>> planner = MpcPlanner(num_samples=32)
        >>> action = planner.act(observation)  # doctest: +SKIP
    """

    def __init__(self, config: MpcPlannerConfig | None = None, **overrides: Any) -> None:
        self.config = build_config(MpcPlannerConfig(), config, overrides)
        c = self.config
        self._fan = PredictivePlanner()
        checks = c.horizon_frames * c.substeps
        self._step = FORECAST_FRAME_PERIOD_S / c.substeps  # [s] between checks
        self._times = np.arange(1, checks + 1) * self._step  # [T] s from now
        knot_length = c.horizon_frames * FORECAST_FRAME_PERIOD_S / c.knots
        self._knot_of = np.minimum(((self._times - 1e-9) // knot_length).astype(int), c.knots - 1)
        frame = np.ceil(self._times / FORECAST_FRAME_PERIOD_S - 1e-9) - 1
        self._weights = c.discount**frame / c.substeps  # [T]
        # the intrusion term looks ``ahead`` checks past each check time, so humans are
        # forecast that far past the horizon
        self._ahead = round(c.intrusion_horizon / self._step) if c.intrusion_weight > 0.0 else 0
        self._future_times = np.arange(1, checks + self._ahead + 1) * self._step  # [T + L] s
        self.reset()

    def reset(self) -> None:
        """Drop the warm start and re-draw the random numbers (same seed: same episode)."""
        c = self.config
        self._rng = np.random.default_rng(c.seed)
        z = self._rng.standard_normal((c.forecast_samples, 2))
        self._z = z - z.mean(axis=0) if c.forecast_samples > 1 else z  # centred draws [S, 2]
        self._plan: np.ndarray | None = None  # [knots, 2] unit velocities

    # ------------------------------------------------------------------ sequences
    def sequences(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """Candidate sequences ``[N, knots, 2]`` of unit velocities (all inside the unit disc)."""
        c = self.config
        fan = self._fan.candidates(dict(observation))  # [C, 2]
        parts = [np.repeat(fan[:, None, :], c.knots, axis=1)]
        if self._plan is not None:
            base = self._plan[None]
            noise = self._rng.normal(0.0, c.noise, (c.num_samples, c.knots, 2))
            parts += [base, base + noise]
        sequences = np.concatenate(parts)
        norm = np.linalg.norm(sequences, axis=-1, keepdims=True)
        return np.asarray(sequences / np.maximum(norm, 1.0))

    def human_futures(
        self, observation: Mapping[str, np.ndarray], times: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each shown human's forecast at ``times`` (default: the check times), re-anchored.

        Args:
            observation: One ``crowd`` observation.
            times: ``[T]`` s from now, increasing; the check times when None.

        Returns:
            mean ``[M, T, 2]`` m (relative to the robot), the Cholesky factor ``[M, T, 2, 2]`` of
            its covariance, and the radii ``[M]`` m.
        """
        c = self.config
        times = self._times if times is None else times
        humans, slots = present_humans(observation)
        m, t = humans.shape[0], times.shape[0]
        now, velocity, radii = humans[:, 0:2], humans[:, 2:4], humans[:, 4]
        mean = now[:, None, :] + velocity[:, None, :] * times[None, :, None]
        chol = np.zeros((m, t, 2, 2))
        k = observation["human_mask"].shape[-1]
        forecasts = np.asarray(observation["forecasts"], np.float64).reshape(k, PRED_FRAMES, -1)
        has = np.asarray(observation["forecast_mask"])[slots] > 0.5
        if has.any():
            rows = forecasts[slots[has]]  # [F, 12, 5]
            # the forecast's own origin, one frame before its first: extrapolated backwards
            origin = 2.0 * rows[:, 0, 0:2] - rows[:, 1, 0:2]
            path = np.concatenate([origin[:, None], rows[:, :, 0:2]], axis=1)  # [F, 13, 2]
            spread = np.concatenate([np.zeros((len(rows), 1, 3)), rows[:, :, 2:5]], axis=1)
            speed = (rows[:, 0, 0:2] - origin) / FORECAST_FRAME_PERIOD_S
            speed2 = (speed**2).sum(-1)
            along = ((now[has] - origin) * speed).sum(-1) / np.maximum(speed2, 1e-9)
            lag = np.where(speed2 > 1e-4, np.clip(along, 0.0, c.max_lag), 0.0)  # [F] s
            frames = (lag[:, None] + np.concatenate([[0.0], times])[None]) / (
                FORECAST_FRAME_PERIOD_S
            )  # [F, 1 + T] in frames since the origin
            low = np.minimum(np.floor(frames).astype(int), PRED_FRAMES - 1)
            frac = (frames - low)[..., None]
            index = np.arange(len(rows))[:, None]
            at = path[index, low] + frac * (path[index, low + 1] - path[index, low])
            sp = spread[index, low] + frac * (spread[index, low + 1] - spread[index, low])
            anchored = at[:, 1:] + (now[has] - at[:, 0])[:, None]
            if c.velocity_blend > 0.0:  # near term: the current velocity, read every step
                weight = np.clip(times / c.velocity_blend, 0.0, 1.0)[None, :, None]
                anchored = weight * anchored + (1.0 - weight) * mean[has]
            mean[has] = anchored
            sx, sy, rho = sp[:, 1:, 0], sp[:, 1:, 1], np.clip(sp[:, 1:, 2], -0.99, 0.99)
            chol[has, :, 0, 0] = sx
            chol[has, :, 1, 0] = rho * sy
            chol[has, :, 1, 1] = sy * np.sqrt(1.0 - rho**2)
        return mean, chol, radii

    # ------------------------------------------------------------------ costs
    def costs(self, observation: Mapping[str, np.ndarray], sequences: np.ndarray) -> np.ndarray:
        """Cost ``[N]`` of each sequence ``[N, knots, 2]`` (see the module docstring)."""
        c = self.config
        robot = np.asarray(observation["robot"], np.float64)
        goal, speed, radius = robot[0:2], float(robot[5]), float(robot[4])
        velocity = sequences[:, self._knot_of] * speed  # [N, T, 2] m/s
        path = np.cumsum(velocity * self._step, axis=1)  # [N, T, 2] relative to now
        cost = c.progress_weight * np.linalg.norm(goal - path, axis=-1).mean(axis=1)
        current = robot[2:4] / max(speed, 1e-9)
        change = np.diff(
            np.concatenate([np.broadcast_to(current, (len(sequences), 1, 2)), sequences], axis=1),
            axis=1,
        )
        cost += c.smoothness_weight * (change**2).sum(axis=(1, 2))
        if "walls" in observation and observation["wall_mask"].any():
            segments = np.asarray(observation["walls"], np.float64).reshape(-1, 2, 2)
            segments = segments[observation["wall_mask"] > 0.5]
            gap = point_segment_distance(path, segments).min(axis=-1) - radius - WALL_THICKNESS_M
            cost += c.collision_weight * ((gap < 0.0) * self._weights).sum(axis=1)
        checks = self._times.shape[0]
        future, chol, radii = self.human_futures(observation, self._future_times)
        chol = chol[:, :checks]
        mean = future[:, :checks]
        # humans no sequence can reach within the horizon (4 sigma spread) are left out
        reach = speed * self._times[-1] + radius + radii + c.comfort_distance
        nearest = np.linalg.norm(mean, axis=-1) - 4.0 * chol[..., 0, 0] - 4.0 * chol[..., 1, 1]
        near = (nearest <= reach[:, None]).any(axis=1)
        if self._ahead:
            far_reach = reach + c.intrusion_margin - c.comfort_distance
            near |= (np.linalg.norm(future, axis=-1) <= far_reach[:, None]).any(axis=1)
        if not near.any():
            return np.asarray(cost)
        future, mean, chol, radii = future[near], mean[near], chol[near], radii[near]
        draws = mean[:, :, None, :] + np.einsum("mtij,sj->mtsi", chol, self._z)  # [M, T, S, 2]
        draws = draws.astype(np.float32)
        path32 = path.astype(np.float32)
        dx = path32[:, None, :, None, 0] - draws[None, ..., 0]  # [N, M, T, S]
        dy = path32[:, None, :, None, 1] - draws[None, ..., 1]
        distance2 = dx * dx + dy * dy
        contact = (radius + radii).astype(np.float32)[None, :, None, None]
        p_hit = (distance2 < contact**2).mean(axis=-1)  # [N, M, T]
        depth = np.clip(contact + c.comfort_distance - np.sqrt(distance2), 0.0, None)
        closeness = depth.mean(axis=-1).sum(axis=1)  # [N, T] expected depth [m], over humans
        p_any = 1.0 - np.prod(1.0 - p_hit, axis=1)  # [N, T]
        cost += c.collision_weight * (p_any * self._weights).sum(axis=1)
        cost += c.comfort_weight * (closeness * self._weights).sum(axis=1)
        if self._ahead:
            cost += c.intrusion_weight * (
                self._intrusion(path32, future, contact) * self._weights
            ).sum(axis=1)
        return np.asarray(cost)

    def _intrusion(self, path: np.ndarray, future: np.ndarray, contact: np.ndarray) -> np.ndarray:
        """Depth ``[N, T]`` [m] by which each check point lies where a human will soon be.

        Args:
            path: ``[N, T, 2]`` float32 robot positions at the check times.
            future: ``[M, T + L, 2]`` forecast means at the check times and ``L`` checks beyond.
            contact: ``[1, M, 1, 1]`` float32 robot + human radii.

        Returns:
            Per check time, summed over humans, the deepest overlap of the robot's disc (grown by
            ``intrusion_margin``) with the human's over the next ``L`` checks (the intrusion
            horizon), from the mean forecast.
        """
        ahead = np.lib.stride_tricks.sliding_window_view(
            future[:, 1:].astype(np.float32), self._ahead, axis=1
        )  # [M, T, 2, L]: check t sees t + 1 .. t + L
        dx = path[:, None, :, None, 0] - ahead[None, :, :, 0, :]  # [N, M, T, L]
        dy = path[:, None, :, None, 1] - ahead[None, :, :, 1, :]
        gap = np.sqrt(dx * dx + dy * dy).min(axis=-1)  # [N, M, T]
        depth = np.clip(contact[..., 0] + self.config.intrusion_margin - gap, 0.0, None)
        return np.asarray(depth.sum(axis=1))

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """First velocity of the cheapest sequence, ``float32 [2]`` in the unit disc."""
        observation = aim_at_waypoint(observation)
        sequences = self.sequences(observation)
        best = int(np.argmin(self.costs(observation, sequences)))
        self._plan = sequences[best].copy()
        action = sequences[best, 0]
        norm = math.hypot(*action)
        return (action / max(norm, 1.0)).astype(np.float32)


#: ``intrusion_weight`` and ``intrusion_margin`` [m] of ``mpc_intrusion``, chosen on CrowdNav++
#: validation seeds (see its class).
INTRUSION_WEIGHT, INTRUSION_MARGIN_M = 40.0, 0.3


@register_planner("mpc_intrusion")
class IntrusionAwareMpcPlanner(MpcPlanner):
    """:class:`MpcPlanner` that also keeps off where humans will walk in the next 1.25 s.

    The same planner with ``intrusion_weight`` and ``intrusion_margin`` set (CrowdNav++'s
    intrusion ratio counts the steps at which the robot stands where a human will be within
    1.25 s). Chosen with ``benchmarks/mpc_sweep.py`` on the CrowdNav++ protocol with ``gnn``,
    validation seeds 30000-30199 (not the test set).

    Args:
        config: Horizon, sampling and weights (default: the MPC's, with the intrusion terms on).
        **overrides: Fields of :class:`MpcPlannerConfig` to change.
    """

    def __init__(self, config: MpcPlannerConfig | None = None, **overrides: Any) -> None:
        default = MpcPlannerConfig(
            intrusion_weight=INTRUSION_WEIGHT, intrusion_margin=INTRUSION_MARGIN_M
        )
        super().__init__(config or default, **overrides)
