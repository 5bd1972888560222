"""Deterministic baselines: constant velocity (last displacement) and a least-squares line."""

from __future__ import annotations

import numpy as np

from crowdnav_geo.forecast.base import (
    OBS_FRAMES,
    PRED_FRAMES,
    Forecast,
    Forecaster,
    forecast_from_steps,
    register_forecaster,
)


def _deterministic(step_mean: np.ndarray, history: np.ndarray, mask: np.ndarray) -> Forecast:
    step_cov = np.zeros((*step_mean.shape, 2), dtype=np.float32)
    return forecast_from_steps(step_mean, step_cov, history[:, -1], mask)


@register_forecaster("constant_velocity")
class ConstantVelocityForecaster(Forecaster):
    """Repeats each pedestrian's last observed displacement (p_7 - p_6) for all 12 steps."""

    def _predict_batch(self, history: np.ndarray, mask: np.ndarray) -> Forecast:
        last_step = history[:, -1] - history[:, -2]  # [B, N, 2]
        step_mean = np.broadcast_to(
            last_step[:, None], (len(history), PRED_FRAMES, *last_step.shape[1:])
        )
        return _deterministic(np.ascontiguousarray(step_mean), history, mask)


@register_forecaster("linear")
class LinearForecaster(Forecaster):
    """Fits x(t) and y(t) by least squares over the 8 observed frames and extrapolates the line.

    The forecast starts from the last observed position and moves at the fitted velocity, so it
    differs from constant velocity by averaging the velocity over the whole observation.
    """

    def _predict_batch(self, history: np.ndarray, mask: np.ndarray) -> Forecast:
        times = np.arange(OBS_FRAMES, dtype=np.float32)
        centred = times - times.mean()
        # Slope of the least-squares line through (t, p_t): sum((t - tbar) p_t) / sum((t - tbar)^2).
        slope = np.einsum("t,btnd->bnd", centred, history) / float((centred**2).sum())
        step_mean = np.repeat(slope[:, None], PRED_FRAMES, axis=1).astype(np.float32)
        return _deterministic(step_mean, history, mask)
