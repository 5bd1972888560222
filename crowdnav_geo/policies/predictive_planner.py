"""A prediction-aware sampling planner that acts on CrowdGeo's ``crowd`` observation.

Each step it tries a fixed fan of constant velocities (16 headings x 4 speeds, plus stopping and
heading straight for the goal), rolls each one out over the forecast horizon against the forecast
mean positions of the K nearest humans, and picks the cheapest:

``cost = mean_j |goal - p_j| + collision_weight * sum_j gamma^j [clearance_j < 0]
       + comfort_weight * sum_j gamma^j max(0, margin_j - clearance_j)``

where ``clearance_j`` is the gap between the robot's disc at frame j (0.4 s apart) and the human's
disc at its predicted mean, and ``margin_j = comfort_distance + uncertainty_scale * sigma_j`` widens
with the forecast's uncertainty. Humans without a forecast are extrapolated at constant velocity.
With a ``crowd_walls`` observation, paths are also checked every 0.1 s against the wall segments.
This is a simple model-predictive baseline (like CrowdNav's "ORCA/CADRL with prediction" ablations),
not a learned policy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdnav_geo.envs.config import FORECAST_FRAME_PERIOD_S, PRED_FRAMES
from crowdnav_geo.envs.observation import point_segment_distance, unflatten
from crowdnav_geo.policies.planners import Planner, build_config, goal_direction, register_planner
from crowdnav_geo.policies.waypoints import waypoint

WALL_THICKNESS_M = 0.05  # [m] radius of the simulation's wall segments
FINE_STEPS = 4  # collision checks per forecast frame (every 0.1 s)
WAYPOINT_MARGIN_M = 0.15  # [m] extra clearance of waypoint paths from walls


@dataclass
class PredictivePlannerConfig:
    """Weights of the planner's cost; distances in m."""

    horizon_frames: int = 6  # forecast frames looked at (0.4 s each)
    num_headings: int = 16
    speeds: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)  # fractions of the preferred speed
    collision_weight: float = 50.0
    comfort_weight: float = 10.0
    comfort_distance: float = 0.3  # [m] desired clearance
    # sigmas added to the desired clearance. 0 by measurement: with the gnn forecasts at 20
    # social-force humans (CrowdGeo-v0, seeds 20000-20199) success is 0.970 at 0, 0.915 at 0.25
    # and 0.795 at 1.0 (the margins make the robot wait until it times out); 0.955 vs 0.905 with
    # ORCA humans. The mpc planner is the one that plans on the forecast's uncertainty.
    uncertainty_scale: float = 0.0
    discount: float = 0.9  # gamma per frame: near-term conflicts matter more


@register_planner("predictive")
class PredictivePlanner(Planner):
    """Chooses a holonomic action in [-1, 1]^2 from a ``crowd`` observation.

    Args:
        config: Cost weights. The defaults were picked on 20 circle-crossing episodes (seeds
            0-19) with the oracle forecaster, from 4 settings tried.
        **overrides: Fields of :class:`PredictivePlannerConfig` to change.

    Example:
        >>> planner = PredictivePlanner()
        >>> action = planner.act(observation)  # doctest: +SKIP
    """

    def __init__(self, config: PredictivePlannerConfig | None = None, **overrides: Any) -> None:
        self.config = build_config(PredictivePlannerConfig(), config, overrides)
        c = self.config
        if not 1 <= c.horizon_frames <= PRED_FRAMES:
            raise ValueError(f"horizon_frames must be in [1, {PRED_FRAMES}]")
        angles = np.arange(c.num_headings) * (math.tau / c.num_headings)
        fan = np.array(c.speeds)[:, None, None] * np.stack([np.cos(angles), np.sin(angles)], -1)
        self._fan = np.concatenate([np.zeros((1, 2)), fan.reshape(-1, 2)])  # unit-speed actions
        times = np.arange(1, c.horizon_frames + 1) * FORECAST_FRAME_PERIOD_S
        self._times = times  # [J] s
        self._weights = c.discount ** np.arange(c.horizon_frames)  # [J]
        fine = np.arange(1, FINE_STEPS * c.horizon_frames + 1) / FINE_STEPS  # [4J] in frames
        self._fine_times = fine * FORECAST_FRAME_PERIOD_S
        self._fine_weights = c.discount ** (np.ceil(fine) - 1)
        self._fine_index = np.minimum(np.floor(fine).astype(np.int64), c.horizon_frames - 1)
        self._fine_fraction = fine - self._fine_index

    def candidates(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Candidate actions [C, 2] in the unit disc (the fan plus straight-to-goal moves)."""
        robot = observation["robot"]
        goal = robot[0:2].astype(np.float64)
        speed = float(robot[5])
        distance = float(np.hypot(*goal))
        extra = []
        if distance > 1e-6:
            direction = goal / distance
            reach = min(1.0, distance / (speed * FORECAST_FRAME_PERIOD_S))
            extra = [direction, direction * reach, direction * 0.5 * reach]
        return np.concatenate([self._fan, np.array(extra).reshape(-1, 2)])

    def costs(self, observation: dict[str, np.ndarray], actions: np.ndarray) -> np.ndarray:
        """Cost [C] of holding each candidate action [C, 2] over the horizon."""
        c = self.config
        robot = observation["robot"].astype(np.float64)
        goal, speed, radius = robot[0:2], robot[5], robot[4]
        velocity = actions * speed  # [C, 2] m/s
        path = velocity[:, None, :] * self._times[None, :, None]  # [C, J, 2] relative to now
        cost = np.linalg.norm(goal - path, axis=-1).mean(axis=1)  # mean distance to the goal
        if "walls" in observation:
            cost += self._wall_costs(observation, velocity, float(radius))
        observation = unflatten(observation)
        humans = observation["humans"].astype(np.float64)
        present = observation["human_mask"] > 0.5
        if not present.any():
            return cost
        j = c.horizon_frames
        forecasts = observation["forecasts"][present, :j].astype(np.float64)  # [M, J, 5]
        has_forecast = observation["forecast_mask"][present] > 0.5
        now = humans[present, None, 0:2]  # [M, 1, 2]
        extrapolated = now + humans[present, None, 2:4] * self._times[None, :, None]
        future = np.where(has_forecast[:, None, None], forecasts[..., 0:2], extrapolated)
        sigma = np.where(has_forecast[:, None], forecasts[..., 2:4].max(axis=-1), 0.0)  # [M, J]
        # linear interpolation from now (t = 0) through the frames, every 0.1 s
        future = np.concatenate([now, future], axis=1)  # [M, J + 1, 2]
        sigma = np.concatenate([np.zeros((sigma.shape[0], 1)), sigma], axis=1)
        low, frac = self._fine_index, self._fine_fraction
        future = future[:, low] + frac[None, :, None] * (future[:, low + 1] - future[:, low])
        sigma = sigma[:, low] + frac[None, :] * (sigma[:, low + 1] - sigma[:, low])
        fine_path = velocity[:, None, :] * self._fine_times[None, :, None]  # [C, 4J, 2]
        gap = fine_path[:, :, None, :] - future.transpose(1, 0, 2)[None]  # [C, 4J, M, 2]
        clearance = np.linalg.norm(gap, axis=-1) - (radius + humans[present, 4])[None, None]
        margin = c.comfort_distance + c.uncertainty_scale * sigma.T[None]  # [1, 4J, M]
        hit = (clearance < 0.0).any(axis=2)  # [C, 4J]
        intrusion = np.clip(margin - clearance, 0.0, None).sum(axis=2)
        weights = self._fine_weights / FINE_STEPS  # per-frame weights spread over sub-steps
        cost += c.collision_weight * (hit * weights).sum(axis=1)
        cost += c.comfort_weight * (intrusion * weights).sum(axis=1)
        return cost

    def _wall_costs(
        self, observation: dict[str, np.ndarray], velocity: np.ndarray, radius: float
    ) -> np.ndarray:
        """Collision and comfort cost [C] against the observed wall segments, every 0.1 s."""
        c = self.config
        present = observation["wall_mask"] > 0.5
        if not present.any():
            return np.zeros(velocity.shape[0])
        segments = observation["walls"].reshape(-1, 2, 2)[present].astype(np.float64)
        path = velocity[:, None, :] * self._fine_times[None, :, None]  # [C, 4J, 2]
        clearance = point_segment_distance(path, segments).min(axis=-1) - radius
        clearance -= WALL_THICKNESS_M
        hit = (clearance < 0.0).astype(np.float64)
        close = np.clip(c.comfort_distance - clearance, 0.0, None)
        weights = self._fine_weights
        return c.collision_weight * (hit * weights).max(axis=1) + c.comfort_weight * (
            close * weights
        ).mean(axis=1)

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The cheapest candidate action, ``float32 [2]`` in the unit disc.

        With walls in the observation the cost aims at a visibility-graph waypoint (see
        :mod:`crowdnav_geo.policies.waypoints`) instead of the goal when a wall blocks the way.
        """
        observation = aim_at_waypoint(observation)
        actions = self.candidates(observation)
        best = int(np.argmin(self.costs(observation, actions)))
        return actions[best].astype(np.float32)


def aim_at_waypoint(observation: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The observation with its goal replaced by a visibility-graph waypoint when walls block it."""
    observation = dict(observation)
    if "walls" in observation and observation["wall_mask"].any():
        robot = observation["robot"]
        segments = observation["walls"].reshape(-1, 2, 2)[observation["wall_mask"] > 0.5]
        clearance = float(robot[4]) + WALL_THICKNESS_M + WAYPOINT_MARGIN_M
        target = waypoint(robot[0:2], segments.astype(np.float64), clearance)
        observation["robot"] = robot.copy()
        observation["robot"][0:2] = target
    return observation


@register_planner("goal")
class GoalSeekingPlanner(Planner):
    """Heads straight for the goal at the preferred speed, ignoring everyone (a lower bound)."""

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """Unit action towards the goal, slowing down to stop on it."""
        return goal_direction(observation, FORECAST_FRAME_PERIOD_S).astype(np.float32)
