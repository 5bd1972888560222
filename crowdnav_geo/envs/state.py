"""A read-only snapshot of one robot and the crowd, shared by observation, reward and metrics."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from crowdnav_geo.envs.observe_numba import load_clearance_kernel

if TYPE_CHECKING:
    from crowdnav_geo.crowd.simulation import AgentArrays

_NO_WALLS = np.zeros((0, 2, 2))


@dataclass
class CrowdState:
    """The world as one robot sees it at one control step.

    Attributes:
        robot_position: [2] m.
        robot_velocity: [2] m/s.
        robot_radius: m.
        preferred_speed: m/s.
        heading: rad, world frame.
        goal: [2] m.
        human_positions: [H, 2] m.
        human_velocities: [H, 2] m/s.
        human_radii: [H] m.
        human_present: bool [H].
        human_offsets: [H, 2] m, human position minus robot position.
        human_clearance: [H] m, surface-to-surface distance (inf for absent humans).
        goal_distance: robot centre to goal [m].
        min_clearance: smallest clearance to a present human [m] (inf with nobody).
        wall_segments: [S, 2, 2] m, every wall and obstacle edge (world frame).
    """

    robot_position: np.ndarray
    robot_velocity: np.ndarray
    robot_radius: float
    preferred_speed: float
    heading: float
    goal: np.ndarray
    human_positions: np.ndarray
    human_velocities: np.ndarray
    human_radii: np.ndarray
    human_present: np.ndarray
    human_offsets: np.ndarray
    human_clearance: np.ndarray
    goal_distance: float
    min_clearance: float
    wall_segments: np.ndarray

    @classmethod
    def build(
        cls,
        robot_position: np.ndarray,
        robot_velocity: np.ndarray,
        robot_radius: float,
        preferred_speed: float,
        heading: float,
        goal: np.ndarray,
        human_positions: np.ndarray,
        human_velocities: np.ndarray,
        human_radii: np.ndarray,
        human_present: np.ndarray,
        wall_segments: np.ndarray | None = None,
    ) -> CrowdState:
        """Snapshot of the given arrays, with offsets and clearances computed once.

        The arrays are kept as given, not copied (the simulation hands out fresh arrays every
        step); callers must not modify them afterwards.
        """
        robot = (
            np.asarray(robot_position, dtype=np.float64),
            np.asarray(robot_velocity, dtype=np.float64),
            np.asarray(goal, dtype=np.float64),
        )
        humans = (
            np.asarray(human_positions, dtype=np.float64).reshape(-1, 2),
            np.asarray(human_velocities, dtype=np.float64).reshape(-1, 2),
            np.asarray(human_radii, dtype=np.float64),
            np.asarray(human_present, dtype=bool),
        )
        return cls._assemble(
            robot,
            (robot_radius, preferred_speed, heading),
            humans,
            _NO_WALLS if wall_segments is None else wall_segments,
        )

    @classmethod
    def of_robot(
        cls,
        agents: AgentArrays,
        robot: int,
        robot_radius: float,
        preferred_speed: float,
        heading: float,
        wall_segments: np.ndarray,
    ) -> CrowdState:
        """Robot ``robot``'s snapshot from the simulation's ``agent_arrays()``.

        The same state as :meth:`build` of those rows, without its conversions: the simulation
        hands out fresh float64 arrays of the documented shapes every step, kept here as views.

        Args:
            agents: Positions and velocities ``[R + H, 2]``, robots first.
            robot: Row of the robot, in ``[0, R)``.
            robot_radius: m.
            preferred_speed: m/s.
            heading: rad, world frame.
            wall_segments: ``[S, 2, 2]`` m.
        """
        positions, velocities = agents.positions, agents.velocities
        first_human = agents.robot_goals.shape[0]
        return cls._assemble(
            (positions[robot], velocities[robot], agents.robot_goals[robot]),
            (robot_radius, preferred_speed, heading),
            (positions[first_human:], velocities[first_human:], agents.human_radii,
             agents.human_present),
            wall_segments,
        )  # fmt: skip

    @classmethod
    def _assemble(
        cls,
        robot: tuple[np.ndarray, np.ndarray, np.ndarray],
        robot_scalars: tuple[float, float, float],
        humans: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        wall_segments: np.ndarray,
    ) -> CrowdState:
        """The state of arrays already of the fields' dtypes and shapes, with its clearances.

        The scalars are made Python floats here (a config may give an int radius).

        Args:
            robot: Its position [2] m, velocity [2] m/s and goal [2] m.
            robot_scalars: Its radius [m], preferred speed [m/s] and heading [rad].
            humans: Positions [H, 2] m, velocities [H, 2] m/s, radii [H] m, present bool [H].
            wall_segments: [S, 2, 2] m.
        """
        robot_position, robot_velocity, goal = robot
        robot_radius, preferred_speed, heading = map(float, robot_scalars)
        human_positions, human_velocities, radii, present = humans
        px, py = robot_position.tolist()  # tolist: the cheapest unpacking (and a [2] check)
        kernel = load_clearance_kernel()
        count = human_positions.shape[0]
        if kernel is not None and radii.shape == present.shape == (count,):
            offsets, clearance = np.empty((count, 2)), np.empty(count)
            min_clearance = kernel(
                robot_position, human_positions, radii, robot_radius, present, offsets, clearance
            )
        else:
            offsets, clearance, min_clearance = _clearances(
                robot_position, human_positions, radii, robot_radius, present
            )
        gx, gy = goal.tolist()  # the same float64 differences as numpy's
        return cls(
            robot_position=robot_position,
            robot_velocity=robot_velocity,
            robot_radius=robot_radius,
            preferred_speed=preferred_speed,
            heading=heading,
            goal=goal,
            human_positions=human_positions,
            human_velocities=human_velocities,
            human_radii=radii,
            human_present=present,
            human_offsets=offsets,
            human_clearance=clearance,
            goal_distance=math.hypot(gx - px, gy - py),
            min_clearance=float(min_clearance),
            wall_segments=wall_segments,
        )

    @property
    def num_humans(self) -> int:
        """H, the number of human slots (present or not)."""
        return int(self.human_present.shape[0])


def _clearances(
    robot_position: np.ndarray,
    human_positions: np.ndarray,
    radii: np.ndarray,
    robot_radius: float,
    present: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Offsets [H, 2] m, clearances [H] m and their minimum [m], in numpy.

    The reference of the compiled clearance kernel, and its stand-in without numba: see
    :class:`CrowdState` for the meanings; the minimum is inf with no humans.
    """
    offsets = human_positions - robot_position
    distance = np.sqrt(np.add.reduce(offsets * offsets, axis=1))
    distance -= radii
    distance -= robot_radius
    if np.count_nonzero(present) == present.shape[0]:
        clearance = distance  # everyone present (the common case): nothing to mask
    else:
        clearance = np.where(present, distance, np.inf)
    smallest = float(np.minimum.reduce(clearance)) if clearance.shape[0] else math.inf
    return offsets, clearance, smallest
