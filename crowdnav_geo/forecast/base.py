"""The forecaster contract: absolute history in, Gaussian future positions out (numpy only).

Every forecaster takes ``history`` [B, 8, N, 2] (or [8, N, 2]) absolute positions [m], frames
0.4 s apart with the last one "now", plus a mask [B, N] of pedestrians to forecast, and returns a
:class:`Forecast` over the next 12 frames. Forecasters are looked up by name in a registry
(:func:`register_forecaster`, :func:`make_forecaster`); adding one means writing a class.
"""

from __future__ import annotations

import functools
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from crowdnav_geo.forecast.correlated import ar1_noise
from crowdnav_geo.forecast.gaussians_numba import load_gaussian_kernel
from crowdnav_geo.registry import lookup, registering

OBS_FRAMES = 8  # observed frames (3.2 s)
PRED_FRAMES = 12  # forecast frames (4.8 s)


@dataclass(frozen=True)
class Forecast:
    """Gaussian forecasts of future absolute positions, numpy, float32.

    Leading batch dims ``B`` match the ``history`` given to ``predict`` ([] for one scene).
    The forecast is stored as the per-step displacement Gaussians; the covariances, standard
    deviations and correlations of the positions are derived from them on first access (and
    kept), so a caller that reads only ``mean`` and ``sigma``/``rho`` never builds a 2x2 matrix.

    Attributes:
        mean: [*B, 12, N, 2] predicted absolute positions [m]; zero where ``mask`` is False.
        mask: bool [*B, N] which pedestrians were forecast.
        step_mean: [*B, 12, N, 2] mean per-step displacement [m] (what the network predicts).
        last_position: [*B, N, 2] the last observed position [m], the origin of the cumsum.
        step_moments: [*B, 12, N, 3] each step's displacement variance in x, in y and their
            covariance [m^2] (var_x, var_y, cov_xy); zero where masked and for deterministic
            forecasters.

    Derived (computed once, on first access):
        cov: [*B, 12, N, 2, 2] covariance of the positions [m^2]: the running sum of the
            per-step displacement covariances (steps are independent).
        step_cov: [*B, 12, N, 2, 2] covariance of each step's displacement [m^2].
        sigma: [*B, 12, N, 2] standard deviation of x and y [m].
        rho: [*B, 12, N] correlation of x and y (0 where a standard deviation is 0).
    """

    mean: np.ndarray
    mask: np.ndarray
    step_mean: np.ndarray
    last_position: np.ndarray
    step_moments: np.ndarray

    @functools.cached_property
    def moments(self) -> np.ndarray:
        """[*B, 12, N, 3] var_x, var_y, cov_xy of the positions [m^2] (running sums)."""
        return np.cumsum(self.step_moments, axis=-3, dtype=np.float32)

    @functools.cached_property
    def cov(self) -> np.ndarray:
        """[*B, 12, N, 2, 2] covariance of the predicted positions [m^2]."""
        return _as_matrices(self.moments)

    @functools.cached_property
    def step_cov(self) -> np.ndarray:
        """[*B, 12, N, 2, 2] covariance of each step's displacement [m^2]."""
        return _as_matrices(self.step_moments)

    @functools.cached_property
    def sigma(self) -> np.ndarray:
        """[*B, 12, N, 2] standard deviation of x and y [m]."""
        return np.sqrt(np.maximum(self.moments[..., 0:2], 0.0))

    @functools.cached_property
    def rho(self) -> np.ndarray:
        """[*B, 12, N] correlation of x and y (0 where a standard deviation is 0)."""
        sigma = self.sigma
        denom = sigma[..., 0] * sigma[..., 1]
        positive = denom > 0
        safe = np.where(positive, denom, 1.0)
        return np.where(positive, self.moments[..., 2] / safe, 0.0).astype(np.float32)

    def sample(
        self, num_samples: int, rng: np.random.Generator, step_correlation: float = 0.0
    ) -> np.ndarray:
        """Sample whole trajectories from the per-step Gaussians.

        Args:
            num_samples: S, trajectories per pedestrian.
            rng: The only source of randomness.
            step_correlation: AR(1) correlation of consecutive steps' noise
                (:mod:`~crowdnav_geo.forecast.correlated`); 0 draws every step independently.

        Returns:
            float32 [S, *B, 12, N, 2] sampled absolute positions [m]; zero where masked.

        Raises:
            ValueError: ``num_samples < 1`` or a ``step_correlation`` outside [-1, 1].
        """
        if num_samples < 1:
            raise ValueError(f"num_samples must be >= 1, got {num_samples}")
        noise = rng.standard_normal((num_samples, *self.step_mean.shape)).astype(np.float32)
        noise = ar1_noise(noise, step_correlation, axis=-3)
        chol = cholesky_2x2(self.step_cov)
        steps = self.step_mean + np.einsum("...ij,...j->...i", chol, noise)
        positions = np.cumsum(steps, axis=-3) + self.last_position[..., None, :, :]
        keep = self.mask[..., None, :, None]
        return np.where(keep, positions, 0.0).astype(np.float32)


def cholesky_2x2(cov: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of 2x2 covariances ``[..., 2, 2]``; zero matrices map to zero."""
    a = np.maximum(cov[..., 0, 0], 0.0)
    l00 = np.sqrt(a)
    l10 = np.where(l00 > 0, cov[..., 1, 0] / np.where(l00 > 0, l00, 1.0), 0.0)
    l11 = np.sqrt(np.maximum(cov[..., 1, 1] - l10**2, 0.0))
    out = np.zeros(cov.shape, dtype=np.float32)
    out[..., 0, 0] = l00
    out[..., 1, 0] = l10
    out[..., 1, 1] = l11
    return out


def _as_matrices(moments: np.ndarray) -> np.ndarray:
    """[..., 3] (var_x, var_y, cov_xy) -> float32 [..., 2, 2] symmetric matrices."""
    out = np.empty((*moments.shape[:-1], 2, 2), dtype=np.float32)
    out[..., 0, 0] = moments[..., 0]
    out[..., 1, 1] = moments[..., 1]
    out[..., 0, 1] = moments[..., 2]
    out[..., 1, 0] = moments[..., 2]
    return out


def _masked_forecast(
    step_mean: np.ndarray, step_moments: np.ndarray, last_position: np.ndarray, mask: np.ndarray
) -> Forecast:
    """The :class:`Forecast` of float32 per-step terms, zeroed where ``mask`` is False."""
    if mask.all():  # the common case in the env: skip the masking passes
        last_position = np.array(last_position, dtype=np.float32)  # a copy: often a view
    else:
        keep = mask[..., None, :, None]
        step_mean = np.where(keep, step_mean, 0.0).astype(np.float32)
        step_moments = np.where(keep, step_moments, 0.0).astype(np.float32)
        last_position = np.where(mask[..., None], last_position, 0.0).astype(np.float32)
    mean = np.cumsum(step_mean, axis=-3)  # zero where masked: so are both terms
    mean += last_position[..., None, :, :]
    return Forecast(
        mean=mean,
        mask=mask.astype(bool),
        step_mean=step_mean,
        last_position=last_position,
        step_moments=step_moments,
    )


def forecast_from_steps(
    step_mean: np.ndarray, step_cov: np.ndarray, last_position: np.ndarray, mask: np.ndarray
) -> Forecast:
    """Build a :class:`Forecast` from per-step displacement Gaussians.

    Args:
        step_mean: [*B, 12, N, 2] mean displacement of each step [m].
        step_cov: [*B, 12, N, 2, 2] covariance of each step's displacement [m^2].
        last_position: [*B, N, 2] last observed position [m].
        mask: bool [*B, N].
    """
    moments = np.empty((*step_cov.shape[:-2], 3), dtype=np.float32)
    moments[..., 0] = step_cov[..., 0, 0]
    moments[..., 1] = step_cov[..., 1, 1]
    moments[..., 2] = step_cov[..., 0, 1]
    return _masked_forecast(step_mean.astype(np.float32, copy=False), moments, last_position, mask)


def forecast_from_gaussians(
    step_mean: np.ndarray,
    step_sigma: np.ndarray,
    step_rho: np.ndarray,
    last_position: np.ndarray,
    mask: np.ndarray,
) -> Forecast:
    """Build a :class:`Forecast` from per-step bivariate Gaussians given as sigma and rho.

    What a Social-STGCNN network predicts; no covariance matrix is formed (see
    :attr:`Forecast.cov`, derived when asked for).

    Args:
        step_mean: [*B, 12, N, 2] mean displacement of each step [m].
        step_sigma: [*B, 12, N, 2] its standard deviation in x and y [m].
        step_rho: [*B, 12, N] its x-y correlation.
        last_position: [*B, N, 2] last observed position [m].
        mask: bool [*B, N].
    """
    fast = _compiled_gaussians(step_mean, step_sigma, step_rho, last_position, mask)
    if fast is not None:
        return fast
    moments = np.empty((*step_rho.shape, 3), dtype=np.float32)
    np.square(step_sigma, out=moments[..., 0:2])
    np.multiply(step_rho, step_sigma[..., 0], out=moments[..., 2])
    moments[..., 2] *= step_sigma[..., 1]
    return _masked_forecast(step_mean.astype(np.float32, copy=False), moments, last_position, mask)


def _compiled_gaussians(
    step_mean: np.ndarray,
    step_sigma: np.ndarray,
    step_rho: np.ndarray,
    last_position: np.ndarray,
    mask: np.ndarray,
) -> Forecast | None:
    """:func:`forecast_from_gaussians` in one compiled pass (bit-identical).

    Used for one batch axis, float32 inputs and everyone forecast; None otherwise, or without
    numba.
    """
    if step_rho.ndim != 3 or not mask.all():
        return None
    arrays = (step_mean, step_sigma, step_rho, last_position)
    if any(a.dtype != np.float32 for a in arrays):
        return None
    kernel = load_gaussian_kernel()
    if kernel is None:
        return None
    last = np.array(last_position, dtype=np.float32)  # a copy: often a view of the history
    mean = np.empty(step_mean.shape, dtype=np.float32)
    moments = np.empty((*step_rho.shape, 3), dtype=np.float32)
    derived = {
        "moments": np.empty_like(moments),
        "sigma": np.empty(step_sigma.shape, dtype=np.float32),
        "rho": np.empty(step_rho.shape, dtype=np.float32),
    }
    kernel(step_mean, step_sigma, step_rho, last, mean, moments, *derived.values())
    terms = {"mean": mean, "step_mean": step_mean, "last_position": last, "step_moments": moments}
    forecast = Forecast(mask=mask.astype(bool), **terms)
    forecast.__dict__.update(derived)  # the cached properties, already computed (same values)
    return forecast


def check_history(history: Any, mask: Any | None) -> tuple[np.ndarray, np.ndarray, bool]:
    """Validate and batch a ``predict`` input.

    Args:
        history: [B, 8, N, 2] or [8, N, 2] absolute positions [m].
        mask: bool [B, N] or [N], or None for all present.

    Returns:
        ``(history float32 [B, 8, N, 2], mask bool [B, N], batched)`` where ``batched`` says
        whether the input had a batch axis.

    Raises:
        ValueError: wrong shapes, or NaN/inf in the history of a masked-in pedestrian.
    """
    original = history
    history = np.asarray(history, dtype=np.float32)
    batched = history.ndim == 4
    if history.ndim == 3:
        history = history[None]
    if history.ndim != 4 or history.shape[1] != OBS_FRAMES or history.shape[3] != 2:
        raise ValueError(
            f"history must have shape [B, {OBS_FRAMES}, N, 2] or [{OBS_FRAMES}, N, 2] "
            f"(absolute positions in m), got {tuple(np.shape(history))}"
        )
    batch, _, num_peds, _ = history.shape
    if mask is None:
        mask_array = np.ones((batch, num_peds), dtype=bool)
    else:
        mask_array = np.asarray(mask, dtype=bool)
        if mask_array.ndim == 1 and not batched:
            mask_array = mask_array[None]
        if mask_array.shape != (batch, num_peds):
            expected = f"[{batch}, {num_peds}]" if batched else f"[{num_peds}]"
            raise ValueError(f"mask must have shape {expected}, got {np.shape(mask)}")
    if not math.isfinite(float(history.sum())):  # a NaN/inf somewhere (or an overflowing sum)
        finite = np.isfinite(history).all(axis=(1, 3))
        bad = mask_array & ~finite
        if bad.any():
            scene, ped = (int(i) for i in np.argwhere(bad)[0])
            raise ValueError(
                f"history holds NaN or inf for pedestrian slot {ped} of scene {scene} "
                f"({int(bad.sum())} pedestrian(s) in all); fill missing frames (e.g. repeat the "
                "first known position) or mask the pedestrian out"
            )
    if mask_array.all():  # nothing to zero; a copy, so a forecaster may work in place
        return history.copy() if history is original else history, mask_array, batched
    history = np.where(mask_array[:, None, :, None], history, 0.0).astype(np.float32)
    return history, mask_array, batched


def unbatch(forecast: Forecast) -> Forecast:
    """Drop a batch axis of size 1 (for single-scene input)."""
    return Forecast(
        mean=forecast.mean[0],
        mask=forecast.mask[0],
        step_mean=forecast.step_mean[0],
        last_position=forecast.last_position[0],
        step_moments=forecast.step_moments[0],
    )


class Forecaster:
    """Base class: subclasses implement :meth:`_predict_batch` on validated, batched arrays."""

    #: Registry name, set by :func:`register_forecaster`.
    name: str = ""
    #: Whether the forecast carries uncertainty (``cov`` not all zero).
    probabilistic: bool = False

    def predict(self, history: Any, mask: Any | None = None) -> Forecast:
        """Forecast the next 12 frames.

        Args:
            history: float [B, 8, N, 2] (or [8, N, 2]) absolute positions [m], 0.4 s apart.
            mask: bool [B, N] (or [N]) pedestrians to forecast; None means all.

        Returns:
            A :class:`Forecast` with the same leading batch dims as ``history``.

        Raises:
            ValueError: bad shapes or NaN/inf history of a forecast pedestrian.
        """
        history, mask_array, batched = check_history(history, mask)
        batch, _, num_peds, _ = history.shape
        if num_peds == 0 or batch == 0:
            forecast = empty_forecast(batch, num_peds)
        else:
            forecast = self._predict_batch(history, mask_array)
        return forecast if batched else unbatch(forecast)

    def _predict_batch(self, history: np.ndarray, mask: np.ndarray) -> Forecast:
        raise NotImplementedError


def empty_forecast(batch: int, num_peds: int) -> Forecast:
    """An all-zero forecast of shape [batch, 12, num_peds, ...]."""
    zeros = np.zeros((batch, PRED_FRAMES, num_peds, 2), dtype=np.float32)
    return forecast_from_steps(
        zeros,
        np.zeros((*zeros.shape, 2), dtype=np.float32),
        np.zeros((batch, num_peds, 2), dtype=np.float32),
        np.zeros((batch, num_peds), dtype=bool),
    )


F = TypeVar("F", bound=type[Forecaster])

#: name -> "module:ClassName" (imported on first use, so torch loads only for the GNN).
_REGISTRY: dict[str, str | type[Forecaster]] = {
    "gnn": "crowdnav_geo.forecast.gnn_forecaster:DefaultGNNForecaster",
    "gnn_paper": "crowdnav_geo.forecast.gnn_forecaster:GNNForecaster",
    "gnn_loop": "crowdnav_geo.forecast.gnn_forecaster:LoopGNNForecaster",
    "constant_velocity": "crowdnav_geo.forecast.baselines:ConstantVelocityForecaster",
    "linear": "crowdnav_geo.forecast.baselines:LinearForecaster",
}


def register_forecaster(name: str) -> Callable[[F], F]:
    """Class decorator adding a :class:`Forecaster` subclass to the registry under ``name``."""
    return registering(_REGISTRY, name)


def available_forecasters() -> tuple[str, ...]:
    """Names :func:`make_forecaster` accepts."""
    return tuple(sorted(_REGISTRY))


def forecaster_class(name: str) -> type[Forecaster]:
    """The class registered under ``name`` (imports its module on first use)."""
    entry = lookup("forecaster", name, _REGISTRY)
    if isinstance(entry, str):
        module_name, class_name = entry.split(":")
        entry = getattr(importlib.import_module(module_name), class_name)
        assert isinstance(entry, type)
        _REGISTRY[name] = entry
    return entry


def make_forecaster(name: str, **kwargs: Any) -> Forecaster:
    """Build a forecaster by name (``gnn``, ``constant_velocity``, ``linear``, ...).

    Args:
        name: Registry name.
        **kwargs: Passed to the forecaster's constructor (e.g. ``checkpoint=`` for ``gnn``).
    """
    return forecaster_class(name)(**kwargs)
