"""Step-correlated noise for sampling whole trajectories from per-step Gaussian forecasts.

A probabilistic forecaster predicts one bivariate Gaussian per future step's displacement and
says nothing about how the steps' deviations co-vary. Drawing every step independently (the
reference's sampler) makes a sample's deviation from the mean a random walk. People who walk
faster than forecast, or turn, keep doing so: on the ETH/UCY validation windows, the AR(1)
maximum-likelihood correlation of the whitened residuals of the project's trained networks is
0.56-0.87 (one run of 100: 0.31).

An AR(1) draw keeps every step's Gaussian exactly as predicted and correlates the standard-normal
noise of consecutive steps by ``rho``. :func:`fit_step_correlation` picks ``rho`` by maximum
likelihood of whitened residuals (validation windows, never the test set). ``rho = 0`` is the
independent sampler, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

#: The grid :func:`fit_step_correlation` searches: -0.999 .. 0.999 in steps of 0.001.
RHO_GRID = np.round(np.arange(-999, 1000) / 1000.0, 3)


def check_step_correlation(rho: float) -> float:
    """``rho`` as a float.

    Raises:
        ValueError: ``rho`` not a finite number in [-1, 1].
    """
    value = float(rho)
    if not (math.isfinite(value) and -1.0 <= value <= 1.0):
        raise ValueError(f"step_correlation must be a finite number in [-1, 1], got {rho!r}")
    return value


def ar1_noise(noise: np.ndarray, rho: float, axis: int) -> np.ndarray:
    """Turn independent standard-normal ``noise`` into AR(1) noise along ``axis``.

    ``e[0] = z[0]`` and ``e[t] = rho * e[t-1] + sqrt(1 - rho^2) * z[t]``: every element keeps
    a unit variance and consecutive ones correlate by ``rho``.

    Args:
        noise: Independent standard-normal draws, any shape and float dtype.
        rho: Correlation of consecutive steps, in [-1, 1].
        axis: The step axis.

    Returns:
        ``noise`` itself when ``rho == 0``, else a new array of its shape and dtype.

    Raises:
        ValueError: A bad ``rho``.
    """
    rho = check_step_correlation(rho)
    if rho == 0.0:
        return noise
    out = np.moveaxis(noise.copy(), axis, 0)
    scale = math.sqrt(1.0 - rho * rho)
    for step in range(1, len(out)):
        out[step] *= scale
        out[step] += rho * out[step - 1]
    return np.moveaxis(out, 0, axis)


def ar1_log_likelihood(residuals: np.ndarray, rhos: np.ndarray) -> np.ndarray:
    """Log-likelihood [nats] of whitened residuals under AR(1) noise, for each of ``rhos``.

    Conditional on each sequence's first step (which every ``rho`` scores alike).

    Args:
        residuals: ``[M, T, D]`` whitened residuals of M sequences of T steps.
        rhos: ``[K]`` correlations in (-1, 1).

    Returns:
        float64 ``[K]`` summed over sequences, steps 1..T-1 and dimensions.
    """
    e = np.asarray(residuals, dtype=np.float64)
    now, before = e[:, 1:], e[:, :-1]
    s_now, s_cross, s_before = (now * now).sum(), (now * before).sum(), (before * before).sum()
    count = now.size
    rhos = np.asarray(rhos, dtype=np.float64)
    innovation = 1.0 - rhos**2
    quad = s_now - 2.0 * rhos * s_cross + rhos**2 * s_before
    return -0.5 * count * np.log(innovation) - quad / (2.0 * innovation)


def fit_step_correlation(residuals: np.ndarray) -> float:
    """The maximum-likelihood AR(1) correlation of whitened residuals, on :data:`RHO_GRID`.

    Args:
        residuals: ``[M, T, D]`` whitened residuals (T >= 2), e.g.
            :func:`~crowdnav_geo.forecast.evaluate.whitened_residuals` of validation windows.

    Raises:
        ValueError: Fewer than 2 steps, no sequence, or a non-finite residual.
    """
    e = np.asarray(residuals, dtype=np.float64)
    if e.ndim != 3 or e.shape[0] < 1 or e.shape[1] < 2:
        raise ValueError(f"residuals must be [M >= 1, T >= 2, D], got shape {e.shape}")
    if not np.isfinite(e).all():
        raise ValueError("residuals must be finite (a forecast with a zero covariance?)")
    return float(RHO_GRID[int(np.argmax(ar1_log_likelihood(e, RHO_GRID)))])
