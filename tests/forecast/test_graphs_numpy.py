"""The numpy inference graph and the lean predict path against the torch ones, bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from crowdnav_geo.forecast.base import forecast_from_gaussians, forecast_from_steps
from crowdnav_geo.forecast.datasets import split_windows
from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster, LoopGNNForecaster
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs
from crowdnav_geo.forecast.graphs_numpy import complete_inverse_graphs, numpy_graph_supported


def _scenes(rng: np.random.Generator, batch: int, peds: int) -> tuple[np.ndarray, np.ndarray]:
    start = rng.uniform(-5, 5, (batch, 1, peds, 2))
    history = (start + np.cumsum(rng.normal(0.3, 0.1, (batch, 8, peds, 2)), axis=1)).astype(
        np.float32
    )
    if peds >= 4:
        history[:, :, 0] = history[:, :, 1]  # two pedestrians at the same place
        history[:, 3:, 2] = history[:, 3:, 3] + 1.0  # equal displacements: weight 0, not 1e7
    mask = rng.random((batch, peds)) > 0.25
    mask[:, :1] = True
    return np.where(mask[:, None, :, None], history, 0.0).astype(np.float32), mask


@pytest.mark.parametrize("kernel_on", ["displacements", "positions"])
@pytest.mark.parametrize(("batch", "peds"), [(1, 1), (1, 10), (4, 7), (16, 20)])
def test_numpy_graph_equals_build_graphs(batch: int, peds: int, kernel_on: str) -> None:
    history, mask = _scenes(np.random.default_rng(batch * 100 + peds), batch, peds)
    config = GraphConfig(kernel_on=kernel_on)  # type: ignore[arg-type]
    for use in (np.ones_like(mask), mask):
        ours = complete_inverse_graphs(history, use, kernel_on)
        reference = build_graphs(torch.from_numpy(history), torch.from_numpy(use), config)
        assert ours.dtype == np.float32
        np.testing.assert_array_equal(ours, reference.numpy())
    np.testing.assert_array_equal(
        complete_inverse_graphs(history, None), complete_inverse_graphs(history, np.ones_like(mask))
    )


def test_numpy_graph_on_recorded_windows(data_root: Path) -> None:
    # eth test windows hold equal displacements that float32 cancellation would turn into 1e7
    windows = split_windows("eth", "test", data_root)
    history = windows.obs_positions[:64]
    mask = windows.mask[:64]
    reference = build_graphs(torch.from_numpy(history), torch.from_numpy(mask), GraphConfig())
    np.testing.assert_array_equal(complete_inverse_graphs(history, mask), reference.numpy())


def test_only_the_default_graph_takes_the_numpy_path() -> None:
    assert numpy_graph_supported(GraphConfig())
    assert numpy_graph_supported(GraphConfig(kernel_on="positions"))
    assert not numpy_graph_supported(GraphConfig(graph="fov"))
    assert not numpy_graph_supported(GraphConfig(kernel="exp"))


@pytest.mark.parametrize("weights", ["paper", "loop_social_force"])
@pytest.mark.parametrize("masked", [False, True])
def test_lean_predict_equals_the_torch_path(
    masked: bool, weights: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    history, mask = _scenes(np.random.default_rng(3), 3, 9)
    use = mask if masked else None
    # the paper's weights (kernel on displacements) and the loop variant's for simulated crowds
    # (kernel on positions, residual from constant velocity)
    if weights == "paper":
        forecaster = GNNForecaster()
    else:
        forecaster = LoopGNNForecaster(weights="social_force")
    assert numpy_graph_supported(forecaster.graph)
    lean = forecaster.predict(history, use)
    monkeypatch.setattr(GNNForecaster, "numpy_graphs", False)
    torch_path = forecaster.predict(history, use)
    for key in ("mean", "cov", "sigma", "rho", "step_mean", "step_cov", "last_position", "mask"):
        np.testing.assert_array_equal(getattr(lean, key), getattr(torch_path, key), err_msg=key)


def test_forecast_from_gaussians_equals_the_covariance_route() -> None:
    rng = np.random.default_rng(0)
    mean = rng.normal(0, 0.3, (2, 12, 5, 2)).astype(np.float32)
    sigma = rng.uniform(0.05, 0.5, (2, 12, 5, 2)).astype(np.float32)
    rho = rng.uniform(-0.9, 0.9, (2, 12, 5)).astype(np.float32)
    last = rng.normal(0, 3, (2, 5, 2)).astype(np.float32)
    mask = np.array([[True] * 5, [True, False, True, True, False]])
    cross = rho * sigma[..., 0] * sigma[..., 1]
    step_cov = np.stack(
        [np.stack([sigma[..., 0] ** 2, cross], -1), np.stack([cross, sigma[..., 1] ** 2], -1)], -2
    )
    lean = forecast_from_gaussians(mean, sigma, rho, last, mask)
    full = forecast_from_steps(mean, step_cov, last, mask)
    for key in ("mean", "cov", "sigma", "rho", "step_cov", "step_mean", "last_position"):
        np.testing.assert_array_equal(getattr(lean, key), getattr(full, key), err_msg=key)
    # derived from the covariances the old way: sigma = sqrt(diag(cov)), rho = cov_xy / product
    cov = full.cov
    np.testing.assert_array_equal(lean.sigma[..., 0], np.sqrt(cov[..., 0, 0]))
    assert np.all(lean.mean[1, :, 1] == 0) and np.all(lean.cov[1, :, 4] == 0)
    assert lean.cov is lean.cov  # derived once


def test_numpy_graph_is_exact_far_from_the_origin() -> None:
    # positions up to ~1e4 m with all float32 digits: the rounded displacements still agree
    rng = np.random.default_rng(7)
    history = (rng.uniform(-1e4, 1e4, (2, 1, 12, 2)) + rng.normal(0, 0.5, (2, 8, 12, 2))).astype(
        np.float32
    )
    mask = np.ones((2, 12), dtype=bool)
    reference = build_graphs(torch.from_numpy(history), torch.from_numpy(mask), GraphConfig())
    np.testing.assert_array_equal(complete_inverse_graphs(history, mask), reference.numpy())
