"""The online ADE/FDE scoring of one forecast (``EpisodeMetrics._score``), compiled.

Scoring runs once per forecaster frame. The numpy version's dozen passes (a gather of the present
pedestrians, differences, squares, roots, a mean over the 12 frames, sums) cost more than the
arithmetic at a few dozen pedestrians. This kernel makes one pass with the same float64 operations
in the same order: the float32 mean widened to float64 before the difference, ``dx*dx + dy*dy``,
and numpy's pairwise summation (eight running partial sums, then the rest) both for the mean over
the 12 frames (numpy's gather puts the pedestrians outermost, so that mean runs along contiguous
memory) and for the sums over pedestrians (8 to 128 entries), so its sums are bit-identical
(``tests/envs/test_scoring_numba.py``).
:func:`load_scoring_kernel` returns None without numba; the caller then uses numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from crowdnav_geo.compiled import compile_kernel

#: Longest pedestrian axis whose sum follows numpy's pairwise loop without recursion.
MAX_PEDESTRIANS = 128


def _score_kernel(
    truth: np.ndarray,
    truth_present: np.ndarray,
    start: int,
    mean: np.ndarray,
    mask: np.ndarray,
    valid: np.ndarray,
    ade: np.ndarray,
    fde: np.ndarray,
    sums: np.ndarray,
) -> int:
    """Score a forecast; return the number M of scored pedestrians.

    Args:
        truth: float64 [24, H, 2] ring of true positions [m] (each frame twice, see ``_score``).
        truth_present: bool [24, H] presence in that ring.
        start: first ring row of the forecast's 12 future frames.
        mean: float [12, H, 2] forecast positions [m] (12 frames: the pairwise mean needs 8+).
        mask: bool [H] pedestrians forecast.
        valid: bool [H] out: forecast and present in all 12 frames.
        ade: float64 [H] out: the first M entries hold each scored pedestrian's ADE [m].
        fde: float64 [H] out: the same for FDE [m].
        sums: float64 [2] out: ``ade[:M].sum()`` and ``fde[:M].sum()`` as numpy adds them.
    """
    frames, peds = mean.shape[0], mean.shape[1]
    errors = np.empty(frames)
    count = 0
    for h in range(peds):
        keep = mask[h]
        for t in range(frames):
            keep = keep and truth_present[start + t, h]
        valid[h] = keep
        if not keep:
            continue
        for t in range(frames):
            dx = np.float64(mean[t, h, 0]) - truth[start + t, h, 0]
            dy = np.float64(mean[t, h, 1]) - truth[start + t, h, 1]
            errors[t] = np.sqrt(dx * dx + dy * dy)
        # numpy gathers the scored pedestrians outermost in memory, so its mean over the 12
        # frames runs along contiguous memory: pairwise, 8 partial sums, then the rest
        total = ((errors[0] + errors[1]) + (errors[2] + errors[3])) + (
            (errors[4] + errors[5]) + (errors[6] + errors[7])
        )
        for t in range(8, frames):
            total += errors[t]
        ade[count] = total / frames
        fde[count] = errors[frames - 1]
        count += 1
    for which in range(2):  # each sum as numpy adds it: 8 partial sums, then the rest
        values = ade if which == 0 else fde
        if count < 8:
            total = 0.0
            for i in range(count):
                total += values[i]
        else:
            partial = values[:8].copy()
            i = 8
            while i < count - count % 8:
                for k in range(8):
                    partial[k] += values[i + k]
                i += 8
            total = ((partial[0] + partial[1]) + (partial[2] + partial[3])) + (
                (partial[4] + partial[5]) + (partial[6] + partial[7])
            )
            while i < count:
                total += values[i]
                i += 1
        sums[which] = total
    return count


def _warm_up(compiled: Callable[..., Any]) -> None:
    truth, present = np.zeros((24, 1, 2)), np.ones((24, 1), bool)
    out = (np.zeros(1, bool), np.zeros(1), np.zeros(1), np.zeros(2))
    for dtype in (np.float32, np.float64):  # contiguous, and a slice of a wider batch
        for mean in (np.zeros((12, 1, 2), dtype), np.zeros((12, 2, 2), dtype)[:, :1]):
            compiled(truth, present, 0, mean, np.ones(1, bool), *out)


@cache
def load_scoring_kernel() -> Callable[..., Any] | None:
    """The compiled kernel (compiled once, cached on disk by numba), or None without numba."""
    return compile_kernel(_score_kernel, "forecast scoring", warm_up=_warm_up)
