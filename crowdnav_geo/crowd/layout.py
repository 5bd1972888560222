"""What a scenario produces: walls, spawns and goals, and the checks that keep them possible."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from crowdnav_geo.errors import SimulationError
from crowdnav_geo.sim.geometry import point_segment_distances, points_in_polygon, polygon_edges
from crowdnav_geo.sim.world import WALL_THICKNESS_M

#: proposal(rng, count) -> candidate positions [count, 2] m
Proposal = Callable[[np.random.Generator, int], np.ndarray]


@dataclass
class ScenarioLayout:
    """The geometry of one episode.

    Attributes:
        walls: Wall segments ``float [S, 2, 2]`` m.
        obstacles: Convex obstacle polygons, each ``float [K, 2]`` m.
        human_starts: ``[H, 2]`` m.
        human_goals: ``[H, 2]`` m.
        robot_starts: ``[R, 2]`` m.
        robot_goals: ``[R, 2]`` m.
        desired_speeds: ``[H]`` m/s, or None to sample them from the social-force config.
        recorded_humans: The humans come from a recording, which may have them overlap each
            other (they are kinematic); robots must still be clear of them.
    """

    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    obstacles: list[np.ndarray] = field(default_factory=list)
    human_starts: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    human_goals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    robot_starts: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    robot_goals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    desired_speeds: np.ndarray | None = None
    recorded_humans: bool = False

    def all_wall_segments(self) -> np.ndarray:
        """Walls plus every obstacle edge, ``[S', 2, 2]`` m."""
        parts = [np.asarray(self.walls, np.float64).reshape(-1, 2, 2)]
        parts += [polygon_edges(np.asarray(p, np.float64)) for p in self.obstacles]
        return np.concatenate(parts, axis=0)


def wall_clearance(points: np.ndarray, layout: ScenarioLayout) -> np.ndarray:
    """Free distance ``[N]`` m from each point to the nearest wall (negative inside obstacles)."""
    points = np.asarray(points, np.float64).reshape(-1, 2)
    segments = layout.all_wall_segments()
    if len(segments) == 0:
        return np.full(len(points), np.inf)
    clearance = point_segment_distances(points, segments).min(axis=1) - WALL_THICKNESS_M
    for polygon in layout.obstacles:
        inside = points_in_polygon(points, np.asarray(polygon, np.float64))
        clearance = np.where(inside, -1.0, clearance)
    return np.asarray(clearance)


def place_without_overlap(
    rng: np.random.Generator,
    proposal: Proposal,
    count: int,
    radius: float,
    layout: ScenarioLayout,
    *,
    occupied: np.ndarray | None = None,
    occupied_radius: float = 0.0,
    clearance: float = 0.1,
    what: str = "human",
    where: str = "scenario",
    max_tries: int = 2000,
    batch: int = 32,
) -> np.ndarray:
    """Draw ``count`` points from ``proposal``, clear of each other, ``occupied`` and the walls.

    Args:
        rng: Source of all randomness.
        proposal: ``(rng, k) -> [k, 2]`` candidate positions [m].
        count: Points to place.
        radius: Body radius [m] of the new points.
        layout: Walls and obstacles to stay clear of.
        occupied: ``[M, 2]`` m already placed bodies.
        occupied_radius: Their radius [m].
        clearance: Extra gap [m] between bodies and to walls.
        what: Noun for error messages ("human", "robot goal").
        where: Scenario description for error messages.
        max_tries: Candidates tried per point before giving up.
        batch: Candidates drawn per proposal call.

    Returns:
        ``[count, 2]`` m.

    Raises:
        SimulationError: A point cannot be placed; the message names which and why.
    """
    placed = np.zeros((count, 2))
    others = (
        np.zeros((0, 2)) if occupied is None else np.asarray(occupied, np.float64).reshape(-1, 2)
    )
    walled = len(layout.all_wall_segments()) > 0 or len(layout.obstacles) > 0
    for index in range(count):
        tries = 0
        chosen = None
        while tries < max_tries and chosen is None:
            candidates = np.asarray(proposal(rng, batch), np.float64).reshape(-1, 2)
            tries += len(candidates)
            # Without walls every clearance is infinite: the test would pass every candidate.
            ok = (
                wall_clearance(candidates, layout) >= radius + clearance
                if walled
                else np.ones(len(candidates), bool)
            )
            if index:
                ok &= _apart(candidates, placed[:index], 2 * radius + clearance)
            if len(others):
                ok &= _apart(candidates, others, radius + occupied_radius + clearance)
            hits = np.flatnonzero(ok)
            if len(hits):
                chosen = candidates[hits[0]]
        if chosen is None:
            raise SimulationError(
                f"{where}: cannot place {what} {index + 1} of {count} (radius {radius} m) without "
                f"overlapping another body or a wall after {max_tries} tries; use fewer agents, "
                "smaller radii or a larger layout"
            )
        placed[index] = chosen
    return placed


def _apart(candidates: np.ndarray, points: np.ndarray, gap: float) -> np.ndarray:
    """Whether each candidate [K, 2] m is at least ``gap`` m from every point [M, 2] m: [K].

    The distance is ``sqrt(dx * dx + dy * dy)``, the same float64 value ``np.linalg.norm``
    gives over the last axis of the offsets (a sum of two squares), so decisions match it.
    """
    dx = candidates[:, 0, None] - points[None, :, 0]
    dy = candidates[:, 1, None] - points[None, :, 1]
    dx *= dx
    dy *= dy
    dx += dy
    return np.asarray((np.sqrt(dx, out=dx) >= gap).all(axis=1))


def validate_layout(
    layout: ScenarioLayout, human_radius: float, robot_radius: float, *, where: str = "layout"
) -> None:
    """Check that every spawn is free and every goal reachable (not inside a wall or obstacle).

    Raises:
        SimulationError: Naming the first offending body or goal and the distance found.
    """
    groups = (
        ("human start", layout.human_starts, human_radius),
        ("robot start", layout.robot_starts, robot_radius),
        ("human goal", layout.human_goals, human_radius),
        ("robot goal", layout.robot_goals, robot_radius),
    )
    for what, points, radius in groups:
        points = np.asarray(points, np.float64).reshape(-1, 2)
        if not np.isfinite(points).all():
            bad = int(np.flatnonzero(~np.isfinite(points).all(axis=1))[0])
            raise SimulationError(f"{where}: {what} {bad} is not finite: {points[bad].tolist()}")
        clearance = wall_clearance(points, layout)
        inside = np.flatnonzero(clearance < radius * 0.999)
        if len(inside):
            i = int(inside[0])
            raise SimulationError(
                f"{where}: {what} {i} at {points[i].round(3).tolist()} is inside a wall or "
                "obstacle "
                f"(free distance {clearance[i]:.3f} m < radius {radius} m)"
            )
    bodies = np.concatenate([layout.robot_starts, layout.human_starts]).reshape(-1, 2)
    num_robots = len(layout.robot_starts)
    radii = np.concatenate(
        [
            np.full(len(layout.robot_starts), robot_radius),
            np.full(len(layout.human_starts), human_radius),
        ]
    )
    if len(bodies) > 1:
        gaps = np.linalg.norm(bodies[:, None] - bodies[None], axis=-1) - (
            radii[:, None] + radii[None]
        )
        np.fill_diagonal(gaps, np.inf)
        if layout.recorded_humans:
            gaps[num_robots:, num_robots:] = np.inf
        a, b = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
        if gaps[a, b] < -1e-9:
            names = ["robot"] * len(layout.robot_starts) + ["human"] * len(layout.human_starts)
            offset = [0] * len(layout.robot_starts) + [len(layout.robot_starts)] * len(
                layout.human_starts
            )
            raise SimulationError(
                f"{where}: {names[a]} {a - offset[a]} and {names[b]} {b - offset[b]} overlap at "
                "spawn "
                f"(gap {gaps[a, b]:.3f} m)"
            )
