"""The compiled online forecast scoring gives numpy's sums bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.metrics import EpisodeMetrics
from crowdnav_geo.envs.scoring_numba import load_scoring_kernel


def scored_episode(seed: int, peds: int, dtype: type, *, compiled: bool, strided: bool):
    """Run 40 frames of forecasts and true positions through one EpisodeMetrics."""
    rng = np.random.default_rng(seed)
    metrics = EpisodeMetrics(0.2, 0.4)
    if not compiled:
        metrics._score = metrics._score_numpy  # type: ignore[method-assign]
    positions = rng.uniform(-5, 5, (peds, 2))
    for frame in range(40):
        positions = positions + rng.normal(0, 0.3, (peds, 2))
        present = rng.random(peds) > 0.1
        metrics.record_frame(positions, present)
        wide = rng.normal(0, 3, (12, peds + 3, 2)).astype(dtype)
        mean = wide[:, 2 : peds + 2] if strided else np.ascontiguousarray(wide[:, :peds])
        mask = rng.random(peds) > 0.2
        forecast = HumanForecast(mean=mean, sigma=mean * 0, rho=mean[..., 0] * 0, mask=mask)
        seen = rng.integers(1, 9, peds) if frame % 3 else np.full(peds, 8)
        metrics.record_forecast(forecast, seen if frame % 5 else None)
    return metrics


def test_kernel_is_installed():
    assert load_scoring_kernel() is not None  # numba comes with .[all]: the fast path is tested


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(("seed", "peds"), [(0, 1), (1, 7), (2, 20), (3, 33)])
@pytest.mark.parametrize("strided", [False, True])
def test_compiled_scores_equal_numpy_bit_for_bit(seed, peds, dtype, strided):
    fast = scored_episode(seed, peds, dtype, compiled=True, strided=strided)
    slow = scored_episode(seed, peds, dtype, compiled=False, strided=strided)
    assert fast.forecasts_scored == slow.forecasts_scored > 0
    assert fast.pairs_scored == slow.pairs_scored
    assert (fast._ade_sum, fast._fde_sum) == (slow._ade_sum, slow._fde_sum)  # exact floats
    for name in ("_seen_pairs", "_seen_ade_sum", "_seen_fde_sum"):
        assert getattr(fast, name).tobytes() == getattr(slow, name).tobytes(), name
    assert fast.summary("timeout", 16.0) == slow.summary("timeout", 16.0)


def test_sampled_forecasts_take_the_numpy_path():
    metrics = EpisodeMetrics(0.2, 0.4)
    calls = []
    original = metrics._score_numpy
    metrics._score_numpy = lambda *args: calls.append(1) or original(*args)  # type: ignore[method-assign]
    mean = np.zeros((12, 2, 2))
    forecast = HumanForecast(
        mean=mean, sigma=mean, rho=mean[..., 0], mask=np.ones(2, bool), samples=mean[None]
    )
    metrics.record_frame(np.zeros((2, 2)), np.ones(2, bool))
    metrics.record_forecast(forecast)
    for _ in range(12):
        metrics.record_frame(np.ones((2, 2)), np.ones(2, bool))
    assert calls == [1] and metrics.forecasts_scored == 1
    assert metrics.summary("timeout", 5.0)["forecast_min_ade"] == pytest.approx(np.sqrt(2))
