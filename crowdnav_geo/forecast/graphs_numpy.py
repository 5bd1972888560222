"""The ``complete`` + ``inverse`` graphs (Social-STGCNN's) in numpy, for inference.

:func:`crowdnav_geo.forecast.graphs.build_graphs` builds every registered graph with torch; for one
small scene its ~30 tensor operations cost more than the network they feed. This module computes
the graphs the shipped weights use, ``complete`` + ``inverse`` with the kernel on displacements
(the paper's) or on positions, with the same float64 arithmetic in the same order on numpy arrays
(about a third of the operations, each several times cheaper at this size): positions and
displacements rounded to :data:`~crowdnav_geo.forecast.graphs.GRAPH_DECIMALS`,
K_ij = 1 / ||x_i - x_j|| (0 for equal points and on the diagonal) with x the displacement dp or the
position p,
A = I - D^-1/2 (K + I) D^-1/2, zero rows and columns for padded pedestrians, returned as float32.
``tests/forecast/test_graphs_numpy.py`` checks it against ``build_graphs``.
"""

from __future__ import annotations

import numpy as np

from crowdnav_geo.forecast.graphs import GRAPH_DECIMALS, GraphConfig
from crowdnav_geo.forecast.graphs_numba import MAX_PEDESTRIANS, load_graph_kernel

_SCALE = 10.0**GRAPH_DECIMALS


def numpy_graph_supported(config: GraphConfig) -> bool:
    """Whether :func:`complete_inverse_graphs` builds ``config``'s graph."""
    return config.graph == "complete" and config.kernel == "inverse"


def complete_inverse_graphs(
    history: np.ndarray, mask: np.ndarray | None = None, kernel_on: str = "displacements"
) -> np.ndarray:
    """Normalised ``complete`` + ``inverse`` adjacency of every observed step.

    Args:
        history: float [B, T, P, 2] absolute positions [m]; padded slots may hold anything.
        mask: bool [B, P] real pedestrians, or None when all are.
        kernel_on: ``displacements`` or ``positions``, as :class:`GraphConfig`.

    Returns:
        float32 [B, T, P, P] A_t, equal to ``build_graphs(history, mask, GraphConfig(kernel_on=
        kernel_on))``. Computed by the compiled kernel of
        :mod:`~crowdnav_geo.forecast.graphs_numba` (bit-identical) when numba is available.
    """
    batch, steps, peds, _ = history.shape
    compiled = load_graph_kernel() if peds <= MAX_PEDESTRIANS else None
    if compiled is None:
        return numpy_complete_inverse_graphs(history, mask, kernel_on)
    masked = mask is not None and not mask.all()
    flags = mask if mask is not None and masked else np.ones((batch, peds), bool)
    out = np.empty((batch, steps, peds, peds), np.float32)
    compiled(
        np.ascontiguousarray(history, np.float64),
        np.ascontiguousarray(flags, bool),
        masked,
        kernel_on == "positions",
        _SCALE,
        out,
    )
    return out


def numpy_complete_inverse_graphs(
    history: np.ndarray, mask: np.ndarray | None = None, kernel_on: str = "displacements"
) -> np.ndarray:
    """:func:`complete_inverse_graphs` in numpy whole-array passes (the compiled kernel's model)."""
    # Positions in units of 0.1 mm, rounded: P = rint(p * 1e4). ``build_graphs`` rounds the
    # displacement P_t / 1e4 - P_{t-1} / 1e4 again, which gives exactly (P_t - P_{t-1}) / 1e4 (the
    # difference of two integers is exact, and the float error before rounding is far below 0.5).
    units = np.rint(history.astype(np.float64) * _SCALE)
    if kernel_on == "positions":
        points = units / _SCALE
    else:
        points = np.zeros_like(units)
        np.subtract(units[:, 1:], units[:, :-1], out=points[:, 1:])
        points /= _SCALE
    x, y = points[..., 0], points[..., 1]  # [B, T, P]
    dx = x[..., :, None] - x[..., None, :]
    dy = y[..., :, None] - y[..., None, :]
    dx *= dx
    dy *= dy
    dx += dy
    distance = np.sqrt(dx, out=dx)  # [B, T, P, P]; exactly 0 on the diagonal
    positive = distance > 0
    kernel = np.divide(1.0, distance, out=np.zeros_like(distance), where=positive)
    pair = None
    if mask is not None and not mask.all():
        pair = (mask[:, :, None] & mask[:, None, :])[:, None]  # [B, 1, P, P]
        kernel *= pair
    eye = np.eye(history.shape[-2])
    kernel += eye  # K + I
    inv_sqrt_degree = np.sqrt(kernel.sum(-1))
    np.divide(1.0, inv_sqrt_degree, out=inv_sqrt_degree)
    kernel *= inv_sqrt_degree[..., :, None]
    kernel *= inv_sqrt_degree[..., None, :]
    laplacian = np.subtract(eye, kernel, out=kernel)
    if pair is not None:
        laplacian *= pair
    return laplacian.astype(np.float32)
