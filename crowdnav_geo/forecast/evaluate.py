"""Best-of-N ADE/FDE, mean-forecast ADE/FDE and NLL of any forecaster on ETH/UCY windows.

Best-of-N as the reference computes it: N samples per pedestrian from
the per-step Gaussians (every step drawn independently, unless a step correlation is given: see
:mod:`~crowdnav_geo.forecast.correlated`), turned into positions by a cumulative sum
from the last observed position; ADE = mean L2 over the 12 steps, FDE = L2 at step 12; the minimum
over the samples is taken per pedestrian (ADE and FDE separately) and averaged over all
pedestrian-windows. Repeated for several sampling seeds: mean, std and per-seed values.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdnav_geo.data import WindowSet
from crowdnav_geo.forecast.base import Forecaster, cholesky_2x2
from crowdnav_geo.forecast.correlated import ar1_noise, check_step_correlation
from crowdnav_geo.forecast.loss import MAX_NLL

DEFAULT_SEEDS = (0, 1, 2)


@dataclass(frozen=True)
class PedestrianForecasts:
    """Forecasts flattened to the M real pedestrian-windows of a split.

    Attributes:
        step_mean: [M, 12, 2] mean per-step displacement [m].
        step_cov: [M, 12, 2, 2] per-step covariance [m^2].
        mean: [M, 12, 2] mean-forecast positions [m].
        last: [M, 2] last observed position [m].
        truth: [M, 12, 2] true future positions [m].
        window: int [M] window index of each pedestrian.
    """

    step_mean: np.ndarray
    step_cov: np.ndarray
    mean: np.ndarray
    last: np.ndarray
    truth: np.ndarray
    window: np.ndarray


def collect_forecasts(
    forecaster: Forecaster, windows: WindowSet, chunk_size: int = 256
) -> PedestrianForecasts:
    """Run ``forecaster`` over every window in chunks sorted by pedestrian count.

    Args:
        forecaster: Any registered forecaster.
        windows: The evaluation windows.
        chunk_size: Windows per ``predict`` call.
    """
    order = np.argsort(windows.num_peds, kind="stable")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("sm", "sc", "mean", "last", "truth", "w")}
    for start in range(0, len(order), chunk_size):
        idx = order[start : start + chunk_size]
        width = int(windows.num_peds[idx].max())
        mask = windows.mask[idx, :width]
        forecast = forecaster.predict(windows.obs_positions[idx, :, :width], mask)
        # [W, 12, P, ...] -> [W, P, 12, ...] -> [M, 12, ...] via the mask.
        parts["sm"].append(np.moveaxis(forecast.step_mean, 2, 1)[mask])
        parts["sc"].append(np.moveaxis(forecast.step_cov, 2, 1)[mask])
        parts["mean"].append(np.moveaxis(forecast.mean, 2, 1)[mask])
        parts["last"].append(forecast.last_position[mask])
        parts["truth"].append(np.moveaxis(windows.pred_positions[idx, :, :width], 2, 1)[mask])
        parts["w"].append(np.broadcast_to(idx[:, None], mask.shape)[mask])
    return PedestrianForecasts(
        step_mean=np.concatenate(parts["sm"]),
        step_cov=np.concatenate(parts["sc"]),
        mean=np.concatenate(parts["mean"]),
        last=np.concatenate(parts["last"]),
        truth=np.concatenate(parts["truth"]),
        window=np.concatenate(parts["w"]),
    )


def best_of_n(
    forecasts: PedestrianForecasts,
    num_samples: int,
    rng: np.random.Generator,
    step_correlation: float = 0.0,
) -> tuple[float, float]:
    """Best-of-``num_samples`` (ADE, FDE) [m] for one sampling seed.

    Args:
        forecasts: The split's forecasts.
        num_samples: N.
        rng: The only source of randomness.
        step_correlation: AR(1) correlation of consecutive steps' noise (0: independent steps,
            the reference's sampler).
    """
    chol = cholesky_2x2(forecasts.step_cov)  # [M, 12, 2, 2]
    ade = np.full(len(forecasts.truth), np.inf, dtype=np.float64)
    fde = np.full(len(forecasts.truth), np.inf, dtype=np.float64)
    # Sample in groups to bound memory: [S', M, 12, 2].
    group = max(1, min(num_samples, 20_000_000 // max(forecasts.truth.size, 1)))
    for start in range(0, num_samples, group):
        count = min(group, num_samples - start)
        noise = rng.standard_normal((count, *forecasts.step_mean.shape), dtype=np.float32)
        noise = ar1_noise(noise, step_correlation, axis=2)
        steps = np.empty_like(noise)
        steps[..., 0] = forecasts.step_mean[..., 0] + chol[..., 0, 0] * noise[..., 0]
        steps[..., 1] = (
            forecasts.step_mean[..., 1]
            + chol[..., 1, 0] * noise[..., 0]
            + chol[..., 1, 1] * noise[..., 1]
        )
        # Error of the cumulative sum from the last position = cumsum(steps) - (truth - last).
        offsets = forecasts.truth - forecasts.last[:, None, :]
        diff = np.cumsum(steps, axis=2, out=steps) - offsets
        errors = np.sqrt(np.einsum("smtd,smtd->smt", diff, diff))  # [S', M, 12]
        ade = np.minimum(ade, errors.mean(-1).min(0))
        fde = np.minimum(fde, errors[..., -1].min(0))
    return float(ade.mean()), float(fde.mean())


def whitened_residuals(forecasts: PedestrianForecasts) -> np.ndarray:
    """float64 [M, 12, 2] true displacements minus the means, in each step's Cholesky frame.

    Standard normal and independent where the forecasts are calibrated and steps independent.

    Raises:
        ValueError: A step without a positive-definite covariance (a deterministic forecast).
    """
    chol = cholesky_2x2(forecasts.step_cov).astype(np.float64)
    if not ((chol[..., 0, 0] > 0) & (chol[..., 1, 1] > 0)).all():
        raise ValueError("whitened residuals need a positive-definite covariance at every step")
    truth = forecasts.truth.astype(np.float64)
    true_steps = np.diff(truth, axis=1, prepend=forecasts.last.astype(np.float64)[:, None, :])
    offset = true_steps - forecasts.step_mean
    first = offset[..., 0] / chol[..., 0, 0]
    second = (offset[..., 1] - chol[..., 1, 0] * first) / chol[..., 1, 1]
    return np.stack([first, second], axis=-1)


def gaussian_nll(forecasts: PedestrianForecasts) -> float:
    """Mean over windows of each window's mean per-step NLL of the true displacements.

    Clamped at -log 1e-20 like the training loss; NaN for deterministic forecasts.
    """
    cov = forecasts.step_cov.astype(np.float64)
    det = cov[..., 0, 0] * cov[..., 1, 1] - cov[..., 0, 1] ** 2
    if not (det > 0).all():
        return math.nan
    true_steps = np.diff(forecasts.truth, axis=1, prepend=forecasts.last[:, None, :])
    d = true_steps - forecasts.step_mean
    inv_quad = (
        cov[..., 1, 1] * d[..., 0] ** 2
        - 2 * cov[..., 0, 1] * d[..., 0] * d[..., 1]
        + cov[..., 0, 0] * d[..., 1] ** 2
    ) / det
    nll = np.minimum(math.log(2 * math.pi) + 0.5 * np.log(det) + 0.5 * inv_quad, MAX_NLL)
    per_ped = nll.mean(-1)
    sums = np.bincount(forecasts.window, weights=per_ped)
    counts = np.bincount(forecasts.window)
    present = counts > 0
    return float((sums[present] / counts[present]).mean())


def mean_forecast(forecasts: PedestrianForecasts) -> np.ndarray:
    """[M, 12, 2] mean-forecast positions [m], for every forecaster alike.

    The last observed position plus the cumulative sum of the predicted per-step means (float64).
    """
    steps = forecasts.step_mean.astype(np.float64)
    return forecasts.last.astype(np.float64)[:, None, :] + np.cumsum(steps, axis=1)


def mean_errors(forecasts: PedestrianForecasts) -> tuple[float, float]:
    """(ADE, FDE) [m] of the mean forecast (:func:`mean_forecast`), per pedestrian-window."""
    errors = np.sqrt(((mean_forecast(forecasts) - forecasts.truth) ** 2).sum(-1))
    return float(errors.mean()), float(errors[:, -1].mean())


def evaluate(
    forecaster: Forecaster,
    windows: WindowSet,
    num_samples: int = 20,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    step_correlation: float = 0.0,
) -> dict[str, Any]:
    """All metrics of ``forecaster`` on ``windows``.

    Args:
        forecaster: Any registered forecaster.
        windows: The evaluation windows.
        num_samples: N of best-of-N.
        seeds: Sampling seeds (best-of-N is averaged over them).
        step_correlation: AR(1) correlation of the samples' consecutive steps (0: independent).

    Returns:
        ``{"ade", "fde"}`` (best-of-N: ``{"mean", "std", "per_seed"}``), ``"ade_mean_forecast"``,
        ``"fde_mean_forecast"``, ``"nll"`` (None when deterministic), ``"num_samples"``,
        ``"seeds"``, ``"pedestrian_windows"``, ``"windows"``, and ``"step_correlation"`` when
        it is not 0.

    Raises:
        ValueError: A bad ``step_correlation`` (before any forecast is made).
    """
    step_correlation = check_step_correlation(step_correlation)
    forecasts = collect_forecasts(forecaster, windows)
    return {
        **evaluate_forecasts(forecasts, num_samples, seeds, step_correlation),
        "windows": len(windows),
    }


def evaluate_forecasts(
    forecasts: PedestrianForecasts,
    num_samples: int = 20,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    step_correlation: float = 0.0,
) -> dict[str, Any]:
    """:func:`evaluate`'s metrics of forecasts already collected (all but ``"windows"``).

    Raises:
        ValueError: A bad ``step_correlation``.
    """
    step_correlation = check_step_correlation(step_correlation)
    per_seed = [
        best_of_n(forecasts, num_samples, np.random.default_rng(s), step_correlation) for s in seeds
    ]
    ades = np.array([p[0] for p in per_seed])
    fdes = np.array([p[1] for p in per_seed])
    ade_mean, fde_mean = mean_errors(forecasts)
    nll = gaussian_nll(forecasts)
    extra = {"step_correlation": step_correlation} if step_correlation != 0.0 else {}
    return {
        "ade": {"mean": float(ades.mean()), "std": float(ades.std()), "per_seed": ades.tolist()},
        "fde": {"mean": float(fdes.mean()), "std": float(fdes.std()), "per_seed": fdes.tolist()},
        "ade_mean_forecast": ade_mean,
        "fde_mean_forecast": fde_mean,
        "nll": None if math.isnan(nll) else nll,
        "num_samples": num_samples,
        "seeds": list(seeds),
        "pedestrian_windows": len(forecasts.truth),
        **extra,
    }
