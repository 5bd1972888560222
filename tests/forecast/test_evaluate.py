"""Best-of-N ADE/FDE against a per-pedestrian loop, and on the real test split."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.datasets import split_windows
from crowdnav_geo.forecast.evaluate import (
    PedestrianForecasts,
    best_of_n,
    cholesky_2x2,
    evaluate,
    mean_errors,
    mean_forecast,
)
from tests.forecast.synthetic import synthetic_windows


def test_best_of_n_matches_loop() -> None:
    rng = np.random.default_rng(0)
    m = 7
    a = rng.normal(0, 0.2, (m, 12, 2, 2))
    cov = (a @ np.swapaxes(a, -1, -2) + 0.01 * np.eye(2)).astype(np.float32)
    forecasts = PedestrianForecasts(
        step_mean=rng.normal(0, 0.3, (m, 12, 2)).astype(np.float32),
        step_cov=cov,
        mean=np.zeros((m, 12, 2), np.float32),
        last=rng.normal(0, 1, (m, 2)).astype(np.float32),
        truth=rng.normal(0, 2, (m, 12, 2)).astype(np.float32),
        window=np.arange(m),
    )
    ade, fde = best_of_n(forecasts, 20, np.random.default_rng(5))
    # Same draws, one sample and one pedestrian at a time.
    noise = np.random.default_rng(5).standard_normal((20, m, 12, 2), dtype=np.float32)
    chol = cholesky_2x2(cov)
    ades, fdes = [], []
    for p in range(m):
        best_a, best_f = np.inf, np.inf
        for s in range(20):
            position = forecasts.last[p].astype(np.float64).copy()
            errors = []
            for t in range(12):
                position = position + forecasts.step_mean[p, t] + chol[p, t] @ noise[s, p, t]
                errors.append(np.linalg.norm(position - forecasts.truth[p, t]))
            best_a, best_f = min(best_a, np.mean(errors)), min(best_f, errors[-1])
        ades.append(best_a)
        fdes.append(best_f)
    np.testing.assert_allclose([ade, fde], [np.mean(ades), np.mean(fdes)], rtol=1e-5)


def test_deterministic_forecaster_best_of_n_equals_mean_forecast() -> None:
    windows = synthetic_windows(np.random.default_rng(1), 30)
    metrics = evaluate(make_forecaster("constant_velocity"), windows, seeds=(0, 1))
    assert metrics["ade"]["mean"] == pytest.approx(metrics["ade_mean_forecast"], rel=1e-6)
    assert metrics["ade_mean_forecast"] > 0
    assert metrics["ade"]["std"] < 1e-7 and metrics["nll"] is None
    assert metrics["pedestrian_windows"] == int(windows.mask.sum())


def test_gnn_best_of_20_beats_its_mean_forecast() -> None:
    windows = synthetic_windows(np.random.default_rng(2), 30)
    metrics = evaluate(make_forecaster("gnn"), windows)
    assert metrics["ade"]["mean"] < metrics["ade_mean_forecast"]
    assert metrics["nll"] is not None and np.isfinite(metrics["nll"])
    assert len(metrics["ade"]["per_seed"]) == 3


def test_eth_test_split_counts(data_root: Path) -> None:
    metrics = evaluate(make_forecaster("linear"), split_windows("eth", "test", data_root))
    assert metrics["pedestrian_windows"] == 181 and metrics["windows"] == 70
    assert 0.3 < metrics["ade"]["mean"] < 3.0


def test_mean_forecast_is_the_cumulative_sum_of_step_means() -> None:
    # Every row's mean-forecast ADE/FDE, CV included, comes from the per-step means alone.
    rng = np.random.default_rng(3)
    m = 5
    step_mean = rng.normal(0, 0.3, (m, 12, 2)).astype(np.float32)
    last = rng.normal(0, 2, (m, 2)).astype(np.float32)
    truth = rng.normal(0, 2, (m, 12, 2)).astype(np.float32)
    forecasts = PedestrianForecasts(
        step_mean=step_mean,
        step_cov=np.zeros((m, 12, 2, 2), np.float32),
        mean=np.full((m, 12, 2), 1e3, np.float32),  # a wrong `mean` field must not be used
        last=last,
        truth=truth,
        window=np.arange(m),
    )
    ade, fde = mean_errors(forecasts)
    loop_ade, loop_fde = [], []
    for p in range(m):
        position = last[p].astype(np.float64)
        errors = []
        for t in range(12):
            position = position + step_mean[p, t]
            errors.append(np.linalg.norm(position - truth[p, t]))
        loop_ade.append(np.mean(errors))
        loop_fde.append(errors[-1])
    np.testing.assert_allclose([ade, fde], [np.mean(loop_ade), np.mean(loop_fde)], rtol=1e-6)
    np.testing.assert_allclose(mean_forecast(forecasts)[:, 0], last + step_mean[:, 0], rtol=1e-6)


def test_mean_forecast_columns_for_the_baselines(data_root: Path) -> None:
    windows = split_windows("hotel", "test", data_root)
    cv = evaluate(make_forecaster("constant_velocity"), windows, seeds=(0,))
    linear = evaluate(make_forecaster("linear"), windows, seeds=(0,))
    for metrics in (cv, linear):
        assert 0.1 < metrics["ade_mean_forecast"] < metrics["fde_mean_forecast"] < 3.0
    assert cv["ade_mean_forecast"] != linear["ade_mean_forecast"]
