"""Observation types, chosen by name through ``config.observation.type``.

Adding one means subclassing :class:`ObservationType` and decorating it with
:func:`register_observation`; the environment looks it up in :data:`OBSERVATION_TYPES`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from crowdnav_geo.envs.config import PRED_FRAMES, EnvConfig
from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.observe_numba import load_observe_kernel
from crowdnav_geo.envs.state import CrowdState
from crowdnav_geo.registry import lookup, registering

Observation = dict[str, np.ndarray]


class ObservationType:
    """Base class: a fixed space and a function from the state to a point in it."""

    def __init__(self, config: EnvConfig) -> None:
        self.config = config

    def space(self) -> spaces.Space[Any]:
        """The observation space (fixed for the life of the environment)."""
        raise NotImplementedError

    def observe(self, state: CrowdState, forecast: HumanForecast) -> Observation:
        """The observation of ``state`` with the latest ``forecast``."""
        raise NotImplementedError


OBSERVATION_TYPES: dict[str, type[ObservationType]] = {}


def register_observation(
    name: str,
) -> Callable[[type[ObservationType]], type[ObservationType]]:
    """Class decorator adding an observation type to :data:`OBSERVATION_TYPES` under ``name``."""
    return registering(OBSERVATION_TYPES, name)


def make_observation_type(config: EnvConfig) -> ObservationType:
    """The observation type named by ``config.observation.type``."""
    cls: type[ObservationType] = lookup(
        "observation.type", config.observation.type, OBSERVATION_TYPES
    )
    return cls(config)


#: Columns of ``humans``; of ``forecasts``; of ``robot``.
HUMAN_FEATURES = ("dx", "dy", "vx", "vy", "radius", "present")
FORECAST_FEATURES = ("dx", "dy", "sigma_x", "sigma_y", "rho")
ROBOT_FEATURES = ("goal_dx", "goal_dy", "vx", "vy", "radius", "preferred_speed", "cos_h", "sin_h")
MAX_RADIUS_M = 2.0
MAX_PREFERRED_SPEED_MS = 10.0


@register_observation("crowd")
class CrowdObservation(ObservationType):
    """The robot, its K nearest humans (nearest first) and their forecasts, as a flat Dict of Boxes.

    All positions are relative to the robot, in world axes [m]; velocities in m/s. Every key is a
    1-D Box (SB3 warns on any other shape); :func:`unflatten` gives the shaped views. Keys:

    - ``robot`` [8]: goal_dx, goal_dy, vx, vy, radius, preferred_speed, cos(heading), sin(heading).
    - ``humans`` [K * 6] = [K, 6] in C order: dx, dy, vx, vy, radius, present (1/0) of the K
      nearest humans by clearance, nearest first; absent slots are all zero.
    - ``human_mask`` [K]: 1 for a real human in the slot, else 0.
    - ``forecasts`` [K * 12 * 5] = [K, 12, 5]: for the same humans, each future frame's mean dx,
      dy (relative to the robot now), sigma_x, sigma_y [m] and rho; zero where not forecast.
    - ``forecast_mask`` [K]: 1 where the slot's human has a forecast (0 for all with ``none``).

    Positions are clipped to ``observation.range`` and velocities to ``observation.max_speed``.
    """

    def __init__(self, config: EnvConfig) -> None:
        super().__init__(config)
        obs = config.observation
        k = obs.max_humans
        self.max_humans = k
        r, v = obs.range, obs.max_speed
        self._robot_low = np.array([-r, -r, -v, -v, 0.0, 0.0, -1.0, -1.0], dtype=np.float32)
        self._robot_high = np.array(
            [r, r, v, v, MAX_RADIUS_M, MAX_PREFERRED_SPEED_MS, 1.0, 1.0], dtype=np.float32
        )
        self._human_low = np.tile(np.array([-r, -r, -v, -v, 0.0, 0.0], np.float32), (k, 1))
        self._human_high = np.tile(np.array([r, r, v, v, MAX_RADIUS_M, 1.0], np.float32), (k, 1))
        self._forecast_low = np.tile(
            np.array([-r, -r, 0.0, 0.0, -1.0], np.float32), (k, PRED_FRAMES, 1)
        )
        self._forecast_high = np.tile(np.array([r, r, r, r, 1.0], np.float32), (k, PRED_FRAMES, 1))
        # Every key is a view of one float32 buffer, so that a step zeroes and clips it in one
        # pass each (0 lies inside every bound, so clipping the zero padding changes nothing).
        sizes = {"robot": 8, "humans": 6 * k, "human_mask": k, "forecasts": 5 * PRED_FRAMES * k}
        sizes["forecast_mask"] = k
        ends = np.cumsum(list(sizes.values()))
        self._slices = {
            key: slice(int(end - size), int(end))
            for (key, size), end in zip(sizes.items(), ends, strict=True)
        }
        unit_low, unit_high = np.zeros(k, np.float32), np.ones(k, np.float32)
        lows = (self._robot_low, self._human_low, unit_low, self._forecast_low, unit_low)
        highs = (self._robot_high, self._human_high, unit_high, self._forecast_high, unit_high)
        self._low = np.concatenate([bound.ravel() for bound in lows])
        self._high = np.concatenate([bound.ravel() for bound in highs])
        # the compiled kernel's inputs: both bounds, and the sensor range (negative: none)
        self._bounds = np.stack([self._low, self._high])
        self._sensor = -1.0 if obs.sensor_range is None else float(obs.sensor_range)

    def space(self) -> spaces.Dict:
        """Dict of Boxes (see the class docstring)."""
        k = self.max_humans
        unit = spaces.Box(0.0, 1.0, (k,), np.float32)
        return spaces.Dict(
            {
                "robot": spaces.Box(self._robot_low, self._robot_high, dtype=np.float32),
                "humans": spaces.Box(
                    self._human_low.ravel(), self._human_high.ravel(), dtype=np.float32
                ),
                "human_mask": unit,
                "forecasts": spaces.Box(
                    self._forecast_low.ravel(), self._forecast_high.ravel(), dtype=np.float32
                ),
                "forecast_mask": spaces.Box(0.0, 1.0, (k,), np.float32),
            }
        )

    def observe(self, state: CrowdState, forecast: HumanForecast) -> Observation:
        """Vectorised over humans: one argsort picks the K nearest present ones.

        With numba, one compiled pass (:mod:`~crowdnav_geo.envs.observe_numba`) writes the whole
        observation instead, bit-identical to the numpy passes.
        """
        kernel = load_observe_kernel()
        if kernel is None:
            return self._observe_numpy(state, forecast)
        buffer = np.empty(self._low.shape[0], dtype=np.float32)
        heading = state.heading
        robot = (state.robot_radius, state.preferred_speed, math.cos(heading), math.sin(heading))
        n = kernel(
            buffer,
            *(state.robot_position, state.goal, state.robot_velocity, robot),
            *(state.human_offsets, state.human_velocities, state.human_radii),
            *(state.human_clearance, state.human_present, forecast.mask, forecast.table()),
            *(self.max_humans, self._sensor, self._bounds),
        )
        if n < 0:  # arrays of unexpected shapes: numpy says what is wrong
            return self._observe_numpy(state, forecast)
        return self._views(buffer)

    def _observe_numpy(self, state: CrowdState, forecast: HumanForecast) -> Observation:
        """:meth:`observe` in numpy passes (without numba; the compiled kernel's model)."""
        k = self.max_humans
        buffer = np.zeros(self._low.shape[0], dtype=np.float32)
        observation = self._views(buffer)
        px, py = state.robot_position.tolist()  # tolist: the cheapest unpacking
        gx, gy = state.goal.tolist()
        vx, vy = state.robot_velocity.tolist()
        heading = state.heading
        observation["robot"][:] = (
            gx - px,
            gy - py,
            vx,
            vy,
            state.robot_radius,
            state.preferred_speed,
            math.cos(heading),
            math.sin(heading),
        )
        order = nearest_humans(state, k)
        sensor = self.config.observation.sensor_range
        if sensor is not None and order.shape[0]:
            order = order[np.hypot(*state.human_offsets[order].T) <= sensor]
        n = order.shape[0]
        if n:
            humans = observation["humans"].reshape(k, 6)[:n]
            humans[:, 0:2] = state.human_offsets.take(order, axis=0)
            humans[:, 2:4] = state.human_velocities.take(order, axis=0)
            humans[:, 4] = state.human_radii.take(order)
            humans[:, 5] = 1.0
            observation["human_mask"][:n] = 1.0
            if np.count_nonzero(forecast.mask):  # never with ``none``: its slots stay zero
                has_forecast = forecast.mask.take(order)
                rows = forecast.table().take(order, axis=0)  # [n, 12, 5], zero if not forecast
                rows[..., 0:2] -= state.robot_position.astype(np.float32)
                if np.count_nonzero(has_forecast) < n:
                    rows[~has_forecast] = 0.0
                observation["forecasts"].reshape(k, PRED_FRAMES, 5)[:n] = rows
                observation["forecast_mask"][:n] = has_forecast
        np.maximum(buffer, self._low, out=buffer)  # = np.clip per key, in one pass
        np.minimum(buffer, self._high, out=buffer)
        return observation

    def _views(self, buffer: np.ndarray) -> Observation:
        """The observation's keys as views of ``buffer``."""
        robot, humans, human_mask, forecasts, forecast_mask = self._slices.values()
        return {
            "robot": buffer[robot],
            "humans": buffer[humans],
            "human_mask": buffer[human_mask],
            "forecasts": buffer[forecasts],
            "forecast_mask": buffer[forecast_mask],
        }


def nearest_humans(state: CrowdState, k: int) -> np.ndarray:
    """Indices of the at most ``k`` nearest present humans, nearest first (stable for ties)."""
    clearance = state.human_clearance
    if clearance.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    # absent humans have clearance inf, so they sort after every present one
    return clearance.argsort(kind="stable")[: min(k, np.count_nonzero(state.human_present))]


def unflatten(observation: Observation) -> Observation:
    """Shaped views of a ``crowd`` observation (single or batched along leading axes).

    Returns:
        The same dict with ``humans`` as [..., K, 6] and ``forecasts`` as [..., K, 12, 5].
    """
    k = observation["human_mask"].shape[-1]
    lead = observation["human_mask"].shape[:-1]
    shaped = dict(observation)
    shaped["humans"] = observation["humans"].reshape(*lead, k, len(HUMAN_FEATURES))
    shaped["forecasts"] = observation["forecasts"].reshape(
        *lead, k, PRED_FRAMES, len(FORECAST_FEATURES)
    )
    return shaped


#: Columns of ``walls``: the segment's end points relative to the robot [m].
WALL_FEATURES = ("x0", "y0", "x1", "y1")


@register_observation("crowd_walls")
class CrowdWallsObservation(CrowdObservation):
    """The ``crowd`` observation plus the nearest wall segments (corridor and doorway ids use it).

    Extra keys:

    - ``walls`` [L * 4] = [L, 4]: end points (x0, y0, x1, y1) of the L = ``observation.max_walls``
      wall/obstacle segments nearest to the robot, nearest first, relative to the robot [m];
      clipped to ``observation.range``; zero-padded.
    - ``wall_mask`` [L]: 1 for a real segment in the slot.
    """

    def space(self) -> spaces.Dict:
        """The ``crowd`` keys plus ``walls`` and ``wall_mask``."""
        base = super().space()
        r, walls = self.config.observation.range, self.config.observation.max_walls
        return spaces.Dict(
            {
                **base.spaces,
                "walls": spaces.Box(-r, r, (walls * 4,), np.float32),
                "wall_mask": spaces.Box(0.0, 1.0, (walls,), np.float32),
            }
        )

    def observe(self, state: CrowdState, forecast: HumanForecast) -> Observation:
        """Adds the nearest segments, found with one vectorised point-segment distance."""
        observation = super().observe(state, forecast)
        limit, r = self.config.observation.max_walls, self.config.observation.range
        walls = np.zeros((limit, 4), dtype=np.float32)
        mask = np.zeros(limit, dtype=np.float32)
        segments = state.wall_segments
        if segments.shape[0]:
            distance = point_segment_distance(state.robot_position, segments)
            order = np.argsort(distance, kind="stable")[:limit]
            relative = segments[order] - state.robot_position  # [n, 2, 2]
            walls[: order.shape[0]] = np.clip(relative.reshape(-1, 4), -r, r)
            mask[: order.shape[0]] = 1.0
        observation["walls"] = walls.reshape(-1)
        observation["wall_mask"] = mask
        return observation


def point_segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance [..., S] m from points [..., 2] to segments [S, 2, 2] (centre lines)."""
    start, end = segments[:, 0], segments[:, 1]  # [S, 2]
    direction = end - start
    length2 = np.maximum(np.einsum("si,si->s", direction, direction), 1e-12)
    offset = np.asarray(points)[..., None, :] - start  # [..., S, 2]
    along = np.clip(np.einsum("...si,si->...s", offset, direction) / length2, 0.0, 1.0)
    closest = start + along[..., None] * direction
    return np.linalg.norm(np.asarray(points)[..., None, :] - closest, axis=-1)
