"""The pymunk world: bodies, walls, fixed-dt stepping, collision events and position history.

This package imports neither gym, torch nor pygame (a test checks it).
"""

from crowdnav_geo.sim.geometry import (
    as_segments,
    point_segment_distances,
    point_segment_vectors,
    points_in_polygon,
    polygon_edges,
)
from crowdnav_geo.sim.history import HistoryBuffer
from crowdnav_geo.sim.world import WALL_THICKNESS_M, AgentKind, Collision, CollisionKind, World

__all__ = [
    "WALL_THICKNESS_M",
    "AgentKind",
    "Collision",
    "CollisionKind",
    "HistoryBuffer",
    "World",
    "as_segments",
    "point_segment_distances",
    "point_segment_vectors",
    "points_in_polygon",
    "polygon_edges",
]
