"""The all-present case of :func:`crowdnav_geo.forecast.base.forecast_from_gaussians`, compiled.

At a few dozen pedestrians the numpy version's passes (squares, products, a running sum and an
offset, each a separate array) cost more than the arithmetic. This kernel makes one pass per
pedestrian with the same float32 operations in the same order (no fused multiply-adds), so its
``mean`` and ``step_moments`` are bit-identical to numpy's
(``tests/forecast/test_gaussians_numba.py`` checks it). :func:`load_gaussian_kernel` returns
None when numba is not installed or cannot compile here; the caller then uses numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from crowdnav_geo.compiled import compile_kernel

#: The kernel's signature: any layout in (network outputs are strided views), C layout out.
_SIGNATURE = (
    "void(float32[:, :, :, :], float32[:, :, :, :], float32[:, :, :], float32[:, :, :], "
    "float32[:, :, :, ::1], float32[:, :, :, ::1], float32[:, :, :, ::1], "
    "float32[:, :, :, ::1], float32[:, :, ::1])"
)


def _gaussian_kernel(
    step_mean: np.ndarray,
    step_sigma: np.ndarray,
    step_rho: np.ndarray,
    last_position: np.ndarray,
    mean: np.ndarray,
    moments: np.ndarray,
    position_moments: np.ndarray,
    sigma: np.ndarray,
    rho: np.ndarray,
) -> None:
    """Fill ``mean`` [B, 12, N, 2] m, the step and position moments, sigma and rho (float32).

    ``mean`` is the running sum of ``step_mean`` [B, 12, N, 2] over the 12 steps plus
    ``last_position`` [B, N, 2]; ``moments`` [B, 12, N, 3] m^2 holds sigma_x^2, sigma_y^2 and
    rho * sigma_x * sigma_y of each step (``step_sigma`` [B, 12, N, 2], ``step_rho`` [B, 12, N]);
    ``position_moments`` their running sums (``Forecast.moments``), ``sigma`` [B, 12, N, 2] m and
    ``rho`` [B, 12, N] the positions' standard deviations and correlation (``Forecast.sigma``,
    ``Forecast.rho``: the square roots of the variances, clipped at 0, and the covariance over
    their product, 0 where that product is not positive).
    """
    batch, frames, peds = step_rho.shape
    for b in range(batch):
        for n in range(peds):
            run_x = step_mean[b, 0, n, 0]
            run_y = step_mean[b, 0, n, 1]
            for t in range(frames):
                if t > 0:
                    run_x = run_x + step_mean[b, t, n, 0]
                    run_y = run_y + step_mean[b, t, n, 1]
                mean[b, t, n, 0] = run_x + last_position[b, n, 0]
                mean[b, t, n, 1] = run_y + last_position[b, n, 1]
                sx = step_sigma[b, t, n, 0]
                sy = step_sigma[b, t, n, 1]
                moments[b, t, n, 0] = sx * sx
                moments[b, t, n, 1] = sy * sy
                moments[b, t, n, 2] = (step_rho[b, t, n] * sx) * sy
                for k in range(3):
                    step = moments[b, t, n, k]
                    total = step if t == 0 else position_moments[b, t - 1, n, k] + step
                    position_moments[b, t, n, k] = total
                var_x = position_moments[b, t, n, 0]
                var_y = position_moments[b, t, n, 1]
                std_x = np.sqrt(var_x if not var_x < 0.0 else np.float32(0.0))
                std_y = np.sqrt(var_y if not var_y < 0.0 else np.float32(0.0))
                sigma[b, t, n, 0] = std_x
                sigma[b, t, n, 1] = std_y
                denominator = std_x * std_y
                if denominator > 0.0:
                    rho[b, t, n] = position_moments[b, t, n, 2] / denominator
                else:
                    rho[b, t, n] = 0.0


@cache
def load_gaussian_kernel() -> Callable[..., Any] | None:
    """The compiled kernel (compiled once, cached on disk by numba), or None without numba."""
    return compile_kernel(_gaussian_kernel, "forecast terms", signature=_SIGNATURE)
