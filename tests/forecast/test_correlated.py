"""Step-correlated sampling: the AR(1) noise, its maximum-likelihood fit, and where it is used."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.correlated import (
    RHO_GRID,
    ar1_log_likelihood,
    ar1_noise,
    fit_step_correlation,
)
from crowdnav_geo.forecast.evaluate import (
    PedestrianForecasts,
    best_of_n,
    cholesky_2x2,
    evaluate,
    whitened_residuals,
)
from tests.forecast.synthetic import synthetic_windows


def test_zero_correlation_is_the_independent_draw_itself() -> None:
    noise = np.random.default_rng(0).standard_normal((3, 12, 4, 2)).astype(np.float32)
    assert ar1_noise(noise, 0.0, axis=1) is noise


@pytest.mark.parametrize("rho", [0.5, 0.85, -0.4])
def test_ar1_noise_keeps_unit_variance_and_correlates_neighbours(rho: float) -> None:
    noise = np.random.default_rng(1).standard_normal((200_000, 12, 2)).astype(np.float32)
    out = ar1_noise(noise, rho, axis=1)
    assert out.dtype == np.float32 and out.shape == noise.shape
    assert np.allclose(out.var(axis=(0, 2)), 1.0, atol=0.02)
    lag1 = (out[:, 1:] * out[:, :-1]).mean()
    lag2 = (out[:, 2:] * out[:, :-2]).mean()
    assert lag1 == pytest.approx(rho, abs=0.01)
    assert lag2 == pytest.approx(rho**2, abs=0.01)
    assert np.array_equal(out[:, 0], noise[:, 0])  # the first step is drawn as before


def test_full_correlation_repeats_the_first_step() -> None:
    noise = np.random.default_rng(2).standard_normal((5, 12, 2))
    out = ar1_noise(noise, 1.0, axis=-2)
    assert np.allclose(out, out[:, :1])


@pytest.mark.parametrize("bad", [1.5, -1.01, math.nan, math.inf])
def test_bad_correlation_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="step_correlation"):
        ar1_noise(np.zeros((2, 3)), bad, axis=1)


@pytest.mark.parametrize("rho", [0.0, 0.3, 0.8])
def test_the_fit_recovers_a_known_correlation(rho: float) -> None:
    noise = np.random.default_rng(3).standard_normal((5_000, 12, 2))
    fitted = fit_step_correlation(ar1_noise(noise, rho, axis=1))
    assert fitted == pytest.approx(rho, abs=0.02)
    likelihood = ar1_log_likelihood(ar1_noise(noise, rho, axis=1), RHO_GRID)
    assert RHO_GRID[int(np.argmax(likelihood))] == fitted


def test_the_fit_refuses_unusable_residuals() -> None:
    with pytest.raises(ValueError, match="T >= 2"):
        fit_step_correlation(np.zeros((4, 1, 2)))
    bad = np.zeros((4, 12, 2))
    bad[1, 3, 0] = np.inf
    with pytest.raises(ValueError, match="finite"):
        fit_step_correlation(bad)


def _forecasts(rho: float, m: int = 4_000) -> PedestrianForecasts:
    """Forecasts whose truth deviates from the mean by AR(1) noise of correlation ``rho``."""
    rng = np.random.default_rng(4)
    a = rng.normal(0, 0.1, (m, 12, 2, 2))
    cov = (a @ np.swapaxes(a, -1, -2) + 0.002 * np.eye(2)).astype(np.float32)
    step_mean = rng.normal(0, 0.3, (m, 12, 2)).astype(np.float32)
    last = rng.normal(0, 1, (m, 2)).astype(np.float32)
    noise = ar1_noise(rng.standard_normal((m, 12, 2)), rho, axis=1)
    chol = cholesky_2x2(cov).astype(np.float64)
    steps = step_mean + np.einsum("mtij,mtj->mti", chol, noise)
    truth = (last[:, None, :] + np.cumsum(steps, axis=1)).astype(np.float32)
    mean = last[:, None, :] + np.cumsum(step_mean, axis=1)
    return PedestrianForecasts(step_mean, cov, mean, last, truth, np.arange(m))


def test_whitening_then_fitting_finds_the_truths_correlation() -> None:
    forecasts = _forecasts(0.7)
    residuals = whitened_residuals(forecasts)
    assert residuals.shape == (4_000, 12, 2)
    assert residuals.var() == pytest.approx(1.0, abs=0.05)
    assert fit_step_correlation(residuals) == pytest.approx(0.7, abs=0.03)


def test_whitening_needs_a_covariance() -> None:
    forecasts = _forecasts(0.0, m=3)
    flat = PedestrianForecasts(
        forecasts.step_mean,
        np.zeros_like(forecasts.step_cov),
        forecasts.mean,
        forecasts.last,
        forecasts.truth,
        forecasts.window,
    )
    with pytest.raises(ValueError, match="positive-definite"):
        whitened_residuals(flat)


def test_best_of_n_under_the_truths_correlation_beats_independent_steps() -> None:
    forecasts = _forecasts(0.9, m=2_000)
    independent = best_of_n(forecasts, 20, np.random.default_rng(0))
    correlated = best_of_n(forecasts, 20, np.random.default_rng(0), step_correlation=0.9)
    assert correlated[1] < independent[1]  # FDE: the samples spread like the truth does
    assert best_of_n(forecasts, 20, np.random.default_rng(0), 0.0) == independent


def test_evaluate_records_the_correlation_and_keeps_the_mean_forecast() -> None:
    windows = synthetic_windows(np.random.default_rng(2), 6)
    forecaster = make_forecaster("gnn")
    plain = evaluate(forecaster, windows, seeds=(0,))
    correlated = evaluate(forecaster, windows, seeds=(0,), step_correlation=0.8)
    assert "step_correlation" not in plain and correlated["step_correlation"] == 0.8
    assert correlated["ade_mean_forecast"] == plain["ade_mean_forecast"]
    assert correlated["ade"]["mean"] != plain["ade"]["mean"]
    with pytest.raises(ValueError, match="step_correlation"):
        evaluate(forecaster, windows, step_correlation=2.0)


def test_forecast_samples_correlate_their_steps() -> None:
    windows = synthetic_windows(np.random.default_rng(3), 1)
    forecast = make_forecaster("gnn").predict(windows.obs_positions[0], windows.mask[0])
    plain = forecast.sample(4, np.random.default_rng(0))
    same = forecast.sample(4, np.random.default_rng(0), step_correlation=0.0)
    correlated = forecast.sample(4, np.random.default_rng(0), step_correlation=0.9)
    assert np.array_equal(plain, same) and correlated.shape == plain.shape
    assert np.array_equal(correlated[:, 0], plain[:, 0])  # the first step's draw is shared
    assert not np.array_equal(correlated, plain)
