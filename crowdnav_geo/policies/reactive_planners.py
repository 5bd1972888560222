"""Reactive robots without prediction: ORCA (RVO2 via ``pyrvo``) and the social-force model.

Both see only the humans' current positions and velocities in the observation (forecasts are
ignored), as the ORCA baseline of CrowdNav and CrowdNav++ does. Walls of a ``crowd_walls``
observation are handled by aiming at the visibility-graph waypoint (as the predictive planner
does) and, for the social-force robot, by the model's wall repulsion.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from crowdnav_geo.crowd.config import OrcaConfig, SocialForceConfig
from crowdnav_geo.crowd.social_force import SocialForceModel
from crowdnav_geo.policies.planners import (
    Planner,
    build_config,
    goal_direction,
    present_humans,
    register_planner,
)
from crowdnav_geo.policies.predictive_planner import aim_at_waypoint

#: [m] added to RVO2 planning radii so that touching is never "safe" (as CrowdNav does)
ORCA_RADIUS_MARGIN_M = 0.01


@dataclass
class OrcaPlannerConfig:
    """The robot's ORCA constants (defaults: the crowd's ORCA pedestrians, CrowdNav's values)."""

    orca: OrcaConfig = field(default_factory=OrcaConfig)
    time_step: float = 0.25  # [s] RVO2 step (the control step of the CrowdNav protocols)
    stop_time: float = 0.4  # [s] the preferred velocity slows to stop on the goal within this


@register_planner("orca")
class OrcaPlanner(Planner):
    """ORCA as the robot: RVO2's velocity for the robot among the observed humans.

    Every step one RVO2 simulator holds the robot (preferred velocity: straight at the goal at its
    preferred speed) and every shown human (preferred velocity: its current one), as CrowdNav's
    ORCA robot policy does; the robot's new velocity is the action. Humans are assumed to take
    half of the avoidance, which the invisible-robot protocols do not grant: this is the baseline
    the peers report, not a tuned planner.

    Args:
        config: ORCA constants.
        **overrides: Fields of :class:`OrcaPlannerConfig` to change.

    Raises:
        MissingDependencyError: ``pyrvo`` is not installed (the message names the extra).
    """

    def __init__(self, config: OrcaPlannerConfig | None = None, **overrides: Any) -> None:
        from crowdnav_geo.crowd.orca import require_pyrvo

        self.config = build_config(OrcaPlannerConfig(), config, overrides)
        self._pyrvo = require_pyrvo()

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The robot's ORCA velocity over its preferred speed, ``float32 [2]``."""
        c, o = self.config, self.config.orca
        observation = aim_at_waypoint(observation)
        robot = np.asarray(observation["robot"], np.float64)
        speed, radius = float(robot[5]), float(robot[4])
        preferred = goal_direction(observation, c.stop_time) * speed
        humans, _ = present_humans(observation)
        margin = ORCA_RADIUS_MARGIN_M + o.safety_space
        sim = self._pyrvo.RVOSimulator()
        sim.set_time_step(c.time_step)
        args = (o.neighbor_dist, o.max_neighbors, o.time_horizon, o.time_horizon_obst)
        me = sim.add_agent((0.0, 0.0), *args, radius + margin, speed, tuple(robot[2:4]))
        sim.set_agent_pref_velocity(me, tuple(preferred))
        for row in humans:
            velocity = (float(row[2]), float(row[3]))
            index = sim.add_agent(
                (float(row[0]), float(row[1])), *args, float(row[4]) + margin, o.v_pref, velocity
            )
            sim.set_agent_pref_velocity(index, velocity)
        sim.do_step()
        vx, vy = sim.get_agent_velocity(me).to_tuple()
        action = np.array([vx, vy]) / speed
        return (action / max(1.0, float(np.hypot(*action)))).astype(np.float32)


@dataclass
class SocialForcePlannerConfig:
    """The robot's social-force constants (defaults: the crowd's HM95 values)."""

    social_force: SocialForceConfig = field(
        default_factory=lambda: SocialForceConfig(backend="numpy")
    )
    horizon: float = 0.25  # [s] the force acts this long before the velocity is read
    stop_time: float = 0.4  # [s] slows to stop on the goal within this


@register_planner("social_force")
class SocialForcePlanner(Planner):
    """A social-force robot: the crowd's Helbing-Molnár model with the robot as the pedestrian.

    The robot is pulled at its preferred speed towards the goal (or a wall waypoint) and repelled
    by every shown human (elliptical potential on the body gap, anisotropic weight) and by the
    observed walls; its velocity after ``horizon`` s of that force, capped at the preferred
    speed, is the action.

    Args:
        config: Model constants.
        **overrides: Fields of :class:`SocialForcePlannerConfig` to change.
    """

    def __init__(self, config: SocialForcePlannerConfig | None = None, **overrides: Any) -> None:
        self.config = build_config(SocialForcePlannerConfig(), config, overrides)
        self._open = SocialForceModel(self.config.social_force, np.zeros((0, 2, 2)))

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """The robot's velocity after the social force, over its preferred speed."""
        c = self.config
        observation = aim_at_waypoint(observation)
        robot = np.asarray(observation["robot"], np.float64)
        speed = float(robot[5])
        model = self._open
        if "walls" in observation and observation["wall_mask"].any():
            segments = np.asarray(observation["walls"], np.float64).reshape(-1, 2, 2)
            model = SocialForceModel(c.social_force, segments[observation["wall_mask"] > 0.5])
        model.human_radius = float(robot[4]) if c.social_force.use_body_radii else 0.0
        humans, _ = present_humans(observation)
        model.set_pairs(np.ones((1, len(humans)), dtype=bool), humans[:, 4])
        direction = goal_direction(observation, c.stop_time)
        velocity = model.velocities_after(
            c.horizon,
            positions=np.zeros(1, np.complex128),
            velocities=np.array([robot[2] + 1j * robot[3]]),
            targets=np.array([robot[0] + 1j * robot[1]]),
            desired_speeds=np.array([speed * float(np.hypot(*direction))]),
            max_speeds=np.array([speed]),
            sources=humans[:, 0] + 1j * humans[:, 1],
            source_velocities=humans[:, 2] + 1j * humans[:, 3],
            source_strength=np.ones(len(humans)),
        )[0]
        action = np.array([velocity.real, velocity.imag]) / speed
        return (action / max(1.0, float(np.hypot(*action)))).astype(np.float32)
