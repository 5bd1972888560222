"""The compiled forecast terms equal the numpy ones bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from crowdnav_geo.forecast import base, make_forecaster
from crowdnav_geo.forecast.gaussians_numba import load_gaussian_kernel


def network_like_outputs(seed: int, batch: int, peds: int):
    """Strided float32 views as the network hands them over, plus a history slice."""
    rng = np.random.default_rng(seed)
    raw = torch.from_numpy(rng.normal(0.0, 1.0, (batch, 5, 12, peds)).astype(np.float32))
    raw = raw.permute(0, 2, 3, 1)
    history = rng.uniform(-30, 30, (batch, 8, peds, 2)).astype(np.float32)
    mu, sigma, rho = raw[..., 0:2], torch.exp(raw[..., 2:4]), torch.tanh(raw[..., 4])
    return mu.numpy(), sigma.numpy(), rho.numpy(), history[:, -1]


def numpy_forecast(mu, sigma, rho, last, mask):
    """The numpy path of ``forecast_from_gaussians``."""
    moments = np.empty((*rho.shape, 3), dtype=np.float32)
    np.square(sigma, out=moments[..., 0:2])
    np.multiply(rho, sigma[..., 0], out=moments[..., 2])
    moments[..., 2] *= sigma[..., 1]
    return base._masked_forecast(mu.astype(np.float32, copy=False), moments, last, mask)


def test_kernel_is_installed():
    assert load_gaussian_kernel() is not None  # numba comes with .[all]: the fast path is tested


@pytest.mark.parametrize(("seed", "batch", "peds"), [(0, 1, 10), (1, 3, 7), (2, 16, 20), (3, 1, 1)])
def test_compiled_terms_equal_numpy_bit_for_bit(seed: int, batch: int, peds: int):
    mu, sigma, rho, last = network_like_outputs(seed, batch, peds)
    mask = np.ones((batch, peds), dtype=bool)
    fast = base.forecast_from_gaussians(mu, sigma, rho, last, mask)
    slow = numpy_forecast(mu, sigma, rho, last, mask)
    names = ("mean", "step_moments", "last_position", "step_mean", "mask", "sigma", "rho")
    for name in (*names, "moments", "cov"):
        a, b = np.asarray(getattr(fast, name)), np.asarray(getattr(slow, name))
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert a.tobytes() == np.ascontiguousarray(b).tobytes(), name  # bits, not closeness
    assert fast.last_position is not last  # a copy, not a view of the caller's history


def test_compiled_derived_terms_handle_zero_spread():
    """Zero sigmas (a deterministic step) give rho 0, as the numpy properties do."""
    mu, sigma, rho, last = network_like_outputs(5, 2, 6)
    sigma = sigma.copy()
    sigma[0, :, 2] = 0.0  # no spread at all for one pedestrian
    sigma[1, :3, 4, 0] = 0.0  # none in x for its first steps
    mask = np.ones((2, 6), dtype=bool)
    fast = base.forecast_from_gaussians(mu, sigma, rho, last, mask)
    slow = numpy_forecast(mu, sigma, rho, last, mask)
    assert not fast.rho[0, :, 2].any() and not fast.sigma[0, :, 2].any()
    for name in ("moments", "sigma", "rho"):
        assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes(), name


def test_masked_or_unbatched_inputs_take_the_numpy_path():
    mu, sigma, rho, last = network_like_outputs(4, 2, 5)
    mask = np.ones((2, 5), dtype=bool)
    mask[1, 3] = False
    forecast = base.forecast_from_gaussians(mu, sigma, rho, last, mask)
    assert not forecast.mean[1, :, 3].any() and not forecast.step_moments[1, :, 3].any()
    single = base.forecast_from_gaussians(mu[0], sigma[0], rho[0], last[0], np.ones(5, bool))
    np.testing.assert_array_equal(single.mean, numpy_forecast(mu, sigma, rho, last, mask).mean[0])


def test_predict_is_unchanged_without_the_kernel(monkeypatch):
    """The whole ``predict`` gives the same bits with the compiled terms and without them."""
    forecaster = make_forecaster("gnn")
    rng = np.random.default_rng(5)
    history = np.cumsum(rng.normal(0.3, 0.1, (8, 12, 2)), axis=0).astype(np.float32)
    fast = forecaster.predict(history)
    monkeypatch.setattr(base, "load_gaussian_kernel", lambda: None)
    slow = forecaster.predict(history)
    for name in ("mean", "sigma", "rho", "step_moments"):
        assert (
            np.asarray(getattr(fast, name)).tobytes()
            == np.ascontiguousarray(getattr(slow, name)).tobytes()
        ), name
