"""The intrusion reward term (:func:`~crowdnav_geo.envs.reward.intrusion_term`), compiled.

The term runs every step. Its numpy version makes half a dozen whole-array passes over the
[12, H, 2] forecast (offsets, squares, a comparison, an ``any`` per step) to find one index. This
kernel walks the forecast steps in order and stops at the first intruded one, with the same
float64 arithmetic: a float32 mean widened before the difference, ``dx * dx + dy * dy`` (no
fused multiply-add), compared with the squared limit. Its result is therefore equal to numpy's
(``tests/envs/test_reward_numba.py``). :func:`load_intrusion_kernel` returns None without numba;
the caller then uses numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from crowdnav_geo.compiled import compile_kernel


def _intrusion_kernel(
    mean: np.ndarray,
    mask: np.ndarray,
    radii: np.ndarray,
    robot_radius: float,
    robot_x: float,
    robot_y: float,
) -> int:
    """The first forecast step k whose mean puts a forecast human within reach, or -1.

    Args:
        mean: float32 or float64 [12, H, 2] predicted positions [m].
        mask: bool [H] forecast humans.
        radii: [H] human radii [m].
        robot_radius: [m].
        robot_x: The robot's position [m].
        robot_y: The robot's position [m].
    """
    for k in range(mean.shape[0]):
        for h in range(mean.shape[1]):
            if mask[h]:
                dx = np.float64(mean[k, h, 0]) - robot_x
                dy = np.float64(mean[k, h, 1]) - robot_y
                limit = radii[h] + robot_radius
                if dx * dx + dy * dy < limit * limit:
                    return k
    return -1


def _warm_up(compiled: Callable[..., Any]) -> None:
    """Compile for the env's arrays: a float32 or float64 forecast, the state's read-only radii."""
    radii = np.full(1, 0.3)
    radii.flags.writeable = False
    for dtype in (np.float32, np.float64):
        compiled(np.zeros((12, 1, 2), dtype), np.ones(1, bool), radii, 0.3, 0.0, 0.0)


@cache
def load_intrusion_kernel() -> Callable[..., Any] | None:
    """The compiled kernel (compiled once, cached on disk by numba), or None without numba."""
    return compile_kernel(_intrusion_kernel, "intrusion term", warm_up=_warm_up)
