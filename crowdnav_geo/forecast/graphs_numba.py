""":func:`~crowdnav_geo.forecast.graphs_numpy.complete_inverse_graphs`, compiled.

At the environment's scene sizes the numpy version's dozen whole-array passes ([B, T, P, P]
differences, squares, roots, divisions, sums, products) cost more than the arithmetic. This
kernel makes one pass per observed step with the same float64 operations in the same order,
including numpy's pairwise summation of each row of the kernel matrix (eight running partial sums
for rows of 8 to 128 entries), so its graphs are bit-identical to numpy's
(``tests/forecast/test_graphs_numba.py`` checks it). :func:`load_graph_kernel` returns None when
numba is not installed or cannot compile here; the caller then uses numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from crowdnav_geo.compiled import compile_kernel

#: Longest row whose sum follows numpy's unrolled pairwise loop without recursion (numpy's
#: ``PW_BLOCKSIZE``); larger scenes use the numpy version.
MAX_PEDESTRIANS = 128

_SIGNATURE = (
    "void(float64[:, :, :, ::1], boolean[:, ::1], boolean, boolean, float64, float32[:, :, :, ::1])"
)


def _graph_kernel(
    history: np.ndarray,
    mask: np.ndarray,
    masked: bool,
    on_positions: bool,
    scale: float,
    out: np.ndarray,
) -> None:
    """Fill ``out`` float32 [B, T, P, P] with the normalised adjacency of every observed step.

    Args:
        history: float64 [B, T, P, 2] absolute positions [m].
        mask: bool [B, P] real pedestrians (read only when ``masked``).
        masked: Zero the rows and columns of padded pedestrians.
        on_positions: Kernel on positions, else on displacements.
        scale: Rounding grid, 1 / scale m.
        out: The result, written in full.
    """
    batch, steps, peds = history.shape[0], history.shape[1], history.shape[2]
    x = np.empty(peds)
    y = np.empty(peds)
    kernel = np.empty((peds, peds))
    inverse = np.empty(peds)
    for b in range(batch):
        for t in range(steps):
            for i in range(peds):
                ux = np.rint(history[b, t, i, 0] * scale)
                uy = np.rint(history[b, t, i, 1] * scale)
                if on_positions:
                    x[i] = ux / scale
                    y[i] = uy / scale
                elif t == 0:
                    x[i] = 0.0 / scale
                    y[i] = 0.0 / scale
                else:
                    x[i] = (ux - np.rint(history[b, t - 1, i, 0] * scale)) / scale
                    y[i] = (uy - np.rint(history[b, t - 1, i, 1] * scale)) / scale
            for i in range(peds):
                for j in range(peds):
                    dx = x[i] - x[j]
                    dy = y[i] - y[j]
                    distance = np.sqrt(dx * dx + dy * dy)
                    value = 1.0 / distance if distance > 0.0 else 0.0
                    if masked:
                        value = value * (1.0 if mask[b, i] and mask[b, j] else 0.0)
                    kernel[i, j] = value + (1.0 if i == j else 0.0)
            for i in range(peds):  # row sums as numpy adds them: 8 partial sums, then the rest
                if peds < 8:
                    total = 0.0
                    for j in range(peds):
                        total += kernel[i, j]
                else:
                    partial = kernel[i, :8].copy()
                    j = 8
                    while j < peds - peds % 8:
                        for k in range(8):
                            partial[k] += kernel[i, j + k]
                        j += 8
                    total = ((partial[0] + partial[1]) + (partial[2] + partial[3])) + (
                        (partial[4] + partial[5]) + (partial[6] + partial[7])
                    )
                    while j < peds:
                        total += kernel[i, j]
                        j += 1
                inverse[i] = 1.0 / np.sqrt(total)
            for i in range(peds):
                for j in range(peds):
                    value = (1.0 if i == j else 0.0) - kernel[i, j] * inverse[i] * inverse[j]
                    if masked:
                        value = value * (1.0 if mask[b, i] and mask[b, j] else 0.0)
                    out[b, t, i, j] = np.float32(value)


@cache
def load_graph_kernel() -> Callable[..., Any] | None:
    """The compiled kernel (compiled once, cached on disk by numba), or None without numba."""
    return compile_kernel(_graph_kernel, "complete inverse graphs", signature=_SIGNATURE)
