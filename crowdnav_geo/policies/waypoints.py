"""A visibility-graph waypoint through observed walls (e.g. to a doorway), for local planners.

Nodes are the robot, the goal, and three points around every wall end: pushed 1.2 x
``clearance`` further along its segment (a node at a door jamb lies inside the door) and
diagonally past the end on either side of the wall (so paths can turn through the door). Two
nodes are linked when the straight line between them keeps ``clearance`` from every segment. The
waypoint is the first node on the shortest path (Dijkstra over 2 + 6L nodes) that is more than
0.3 m from the robot; the goal itself when it is in sight or when no path is known.
"""

from __future__ import annotations

import numpy as np

PUSH_FACTOR = 1.2  # wall end points are pushed 1.2 x clearance along their segment
REACHED_M = 0.3  # [m] a waypoint this close counts as reached; head for the next one


def segment_distances(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [E, S] m between path segments p->q [E, 2] and wall segments a->b [S, 2]."""
    p, q = p[:, None, :], q[:, None, :]
    a, b = a[None], b[None]
    d1, d2 = q - p, b - a
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    ap = a - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ap[..., 0] * d2[..., 1] - ap[..., 1] * d2[..., 0]) / cross
        u = (ap[..., 0] * d1[..., 1] - ap[..., 1] * d1[..., 0]) / cross
    crossing = (np.abs(cross) > 1e-12) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)

    def point_to(points: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
        direction = s1 - s0
        length2 = np.maximum((direction**2).sum(-1), 1e-12)
        along = np.clip(((points - s0) * direction).sum(-1) / length2, 0.0, 1.0)
        return np.linalg.norm(points - (s0 + along[..., None] * direction), axis=-1)

    distance = np.minimum.reduce(
        [point_to(p, a, b), point_to(q, a, b), point_to(a, p, q), point_to(b, p, q)]
    )
    return np.where(crossing, 0.0, distance)


def waypoint(goal: np.ndarray, segments: np.ndarray, clearance: float) -> np.ndarray:
    """Where to head now to reach ``goal`` around ``segments``.

    Args:
        goal: [2] goal relative to the robot [m] (the robot is at the origin).
        segments: [S, 2, 2] wall segments relative to the robot [m].
        clearance: distance [m] a path must keep from every segment's centre line.

    Returns:
        [2] the waypoint relative to the robot [m].
    """
    goal = np.asarray(goal, dtype=np.float64)
    if segments.shape[0] == 0:
        return goal
    a, b = segments[:, 0], segments[:, 1]
    direction = b - a
    unit = direction / np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
    push = clearance * PUSH_FACTOR  # a node must itself keep the clearance from the jamb
    ends = np.concatenate([a, b])  # [2S, 2]
    outward = np.concatenate([-unit, unit])
    across = np.stack([-outward[:, 1], outward[:, 0]], axis=1)
    ends = np.concatenate(  # beyond each end, and diagonally around it on both sides
        [ends + push * outward, ends + push * (outward + across), ends + push * (outward - across)]
    )
    nodes = np.concatenate([np.zeros((1, 2)), goal[None], ends])  # 0 = robot, 1 = goal
    n = nodes.shape[0]
    i, j = np.triu_indices(n, k=1)
    blocked: np.ndarray = np.asarray(
        (segment_distances(nodes[i], nodes[j], a, b) < clearance).any(axis=1)
    )
    if not blocked[0]:  # pair (0, 1) comes first: the robot sees the goal
        return goal
    length = np.full((n, n), np.inf)
    free = ~blocked
    edge = np.linalg.norm(nodes[i] - nodes[j], axis=-1)
    length[i[free], j[free]] = edge[free]
    length[j[free], i[free]] = edge[free]
    best = np.full(n, np.inf)
    best[0] = 0.0
    previous = np.full(n, -1)
    done = np.zeros(n, dtype=bool)
    for _ in range(n):
        current = int(np.argmin(np.where(done, np.inf, best)))
        if not np.isfinite(best[current]) or current == 1:
            break
        done[current] = True
        through = best[current] + length[current]
        better = through < best
        best[better] = through[better]
        previous[better] = current
    if not np.isfinite(best[1]):
        return goal
    path = [1]
    while previous[path[-1]] != 0:
        path.append(int(previous[path[-1]]))
    for node in reversed(path):  # the first node not already reached
        if np.linalg.norm(nodes[node]) > REACHED_M:
            return np.asarray(nodes[node])
    return goal
