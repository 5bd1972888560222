"""Vectorised 2-D geometry on points, segments and polygons (numpy only).

Segments are stored as ``float64 [S, 2, 2]`` arrays of ``((x0, y0), (x1, y1))`` endpoints in metres.
Polygons are ``float64 [K, 2]`` vertex arrays (counter-clockwise or clockwise, closed implicitly).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Segment = tuple[tuple[float, float], tuple[float, float]]


def as_segments(segments: Sequence[Segment] | np.ndarray) -> np.ndarray:
    """Return ``segments`` as a ``float64 [S, 2, 2]`` array (``[0, 2, 2]`` when empty)."""
    array = np.asarray(segments, dtype=np.float64)
    if array.size == 0:
        return np.zeros((0, 2, 2))
    if array.ndim != 3 or array.shape[1:] != (2, 2):
        raise ValueError(f"segments must have shape [S, 2, 2], got {array.shape}")
    return array


def polygon_edges(polygon: np.ndarray) -> np.ndarray:
    """Edges of a closed polygon ``[K, 2]`` as segments ``[K, 2, 2]``."""
    return np.stack([polygon, np.roll(polygon, -1, axis=0)], axis=1)


def point_segment_vectors(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Vector from the nearest point of each segment to each point.

    Args:
        points: ``[N, 2]`` m.
        segments: ``[S, 2, 2]`` m.

    Returns:
        ``[N, S, 2]`` m; its norm is the point-segment distance.
    """
    start = segments[:, 0]
    along = segments[:, 1] - start
    length_sq = np.maximum(np.einsum("sk,sk->s", along, along), 1e-12)
    rel = points[:, None, :] - start[None, :, :]
    t = np.clip(np.einsum("nsk,sk->ns", rel, along) / length_sq, 0.0, 1.0)
    return np.asarray(rel - t[..., None] * along[None, :, :])


def point_segment_distances(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance ``[N, S]`` m from each point ``[N, 2]`` to each segment ``[S, 2, 2]``."""
    if len(segments) == 0:
        return np.full((len(points), 0), np.inf)
    return np.asarray(np.linalg.norm(point_segment_vectors(points, segments), axis=-1))


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule: which ``points [N, 2]`` lie inside ``polygon [K, 2]`` -> bool [N]."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = polygon[:, 0], polygon[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.asarray(np.count_nonzero(crosses & (x < x_cross), axis=1) % 2 == 1)
