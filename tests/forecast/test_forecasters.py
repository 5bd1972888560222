"""The forecaster contract the environment relies on (docs/dev/interfaces.md)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast import available_forecasters, make_forecaster

NAMES = ("gnn", "constant_velocity", "linear")


def walkers(rng: np.random.Generator, batch: int | None, peds: int) -> np.ndarray:
    shape = (8, peds, 2) if batch is None else (batch, 8, peds, 2)
    start = rng.uniform(-5, 5, (*shape[:-3], 1, peds, 2))
    return (start + np.cumsum(rng.normal(0.3, 0.05, shape), axis=-3)).astype(np.float32)


def test_import_is_light() -> None:
    code = "import sys, crowdnav_geo.forecast; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_registry_names_and_unknown_name() -> None:
    assert set(NAMES) <= set(available_forecasters())
    with pytest.raises(ConfigError, match="unknown forecaster 'gnnn'"):
        make_forecaster("gnnn")


@pytest.mark.parametrize("name", NAMES)
def test_shapes_batched_and_single(name: str) -> None:
    forecaster = make_forecaster(name)
    rng = np.random.default_rng(0)
    history = walkers(rng, 3, 5)
    mask = np.ones((3, 5), dtype=bool)
    mask[1, 3:] = False
    fc = forecaster.predict(history, mask)
    assert fc.mean.shape == (3, 12, 5, 2) and fc.mean.dtype == np.float32
    assert fc.cov.shape == (3, 12, 5, 2, 2)
    assert fc.sigma.shape == (3, 12, 5, 2) and fc.rho.shape == (3, 12, 5)
    assert np.array_equal(fc.mask, mask)
    assert np.all(fc.mean[1, :, 3:] == 0) and np.all(fc.cov[1, :, 3:] == 0)
    assert np.all(np.abs(fc.rho) <= 1)
    samples = fc.sample(4, np.random.default_rng(1))
    assert samples.shape == (4, 3, 12, 5, 2)
    single = forecaster.predict(history[0], mask[0])
    assert single.mean.shape == (12, 5, 2)
    np.testing.assert_allclose(single.mean, fc.mean[0], atol=1e-5)


def test_gnn_is_probabilistic_and_covariance_grows() -> None:
    fc = make_forecaster("gnn").predict(walkers(np.random.default_rng(2), None, 4))
    variance = fc.cov[..., 0, 0] + fc.cov[..., 1, 1]  # [12, N]
    assert np.all(variance > 0)
    assert np.all(np.diff(variance, axis=0) > 0)  # a sum of per-step covariances
    eigen = np.linalg.eigvalsh(fc.cov.astype(np.float64))
    assert np.all(eigen > 0)


def test_batched_equals_per_scene_with_padding() -> None:
    forecaster = make_forecaster("gnn")
    rng = np.random.default_rng(3)
    a, b = walkers(rng, None, 3), walkers(rng, None, 6)
    history = np.zeros((2, 8, 6, 2), dtype=np.float32)
    history[0, :, :3], history[1] = a, b
    mask = np.zeros((2, 6), dtype=bool)
    mask[0, :3], mask[1] = True, True
    batched = forecaster.predict(history, mask)
    np.testing.assert_allclose(batched.mean[0, :, :3], forecaster.predict(a).mean, atol=1e-5)
    np.testing.assert_allclose(batched.cov[1], forecaster.predict(b).cov, atol=1e-5)


def test_constant_velocity_and_linear_on_a_straight_line() -> None:
    history = (np.arange(8, dtype=np.float32)[:, None, None] * np.array([0.4, -0.2])).astype(
        np.float32
    ) * np.ones((8, 2, 2), dtype=np.float32)
    expected = history[-1] + np.arange(1, 13)[:, None, None] * np.array([0.4, -0.2])
    for name in ("constant_velocity", "linear"):
        fc = make_forecaster(name).predict(history)
        np.testing.assert_allclose(fc.mean, expected, atol=1e-5)
        assert np.all(fc.cov == 0)
        np.testing.assert_array_equal(fc.sample(3, np.random.default_rng(0))[1], fc.mean)


@pytest.mark.parametrize("name", NAMES)
def test_zero_and_one_pedestrian(name: str) -> None:
    forecaster = make_forecaster(name)
    empty = forecaster.predict(np.zeros((2, 8, 0, 2)), np.zeros((2, 0), dtype=bool))
    assert empty.mean.shape == (2, 12, 0, 2)
    assert empty.sample(5, np.random.default_rng(0)).shape == (5, 2, 12, 0, 2)
    one = forecaster.predict(walkers(np.random.default_rng(4), None, 1))
    assert one.mean.shape == (12, 1, 2) and np.isfinite(one.mean).all()
    assert np.isfinite(one.cov).all()


@pytest.mark.parametrize("name", NAMES)
def test_nan_history_raises_unless_masked(name: str) -> None:
    forecaster = make_forecaster(name)
    history = walkers(np.random.default_rng(5), None, 3)
    history[2, 1, 0] = np.nan
    with pytest.raises(ValueError, match="NaN or inf for pedestrian slot 1"):
        forecaster.predict(history)
    fc = forecaster.predict(history, np.array([True, False, True]))
    assert np.isfinite(fc.mean).all()


def test_bad_shapes_raise() -> None:
    forecaster = make_forecaster("constant_velocity")
    with pytest.raises(ValueError, match=r"history must have shape"):
        forecaster.predict(np.zeros((7, 3, 2)))
    with pytest.raises(ValueError, match=r"mask must have shape \[3\]"):
        forecaster.predict(np.zeros((8, 3, 2)), np.ones(4, dtype=bool))


def test_sampling_is_seeded() -> None:
    fc = make_forecaster("gnn").predict(walkers(np.random.default_rng(6), 2, 3))
    a = fc.sample(10, np.random.default_rng(11))
    b = fc.sample(10, np.random.default_rng(11))
    c = fc.sample(10, np.random.default_rng(12))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # The sample mean approaches the forecast mean.
    many = fc.sample(4000, np.random.default_rng(0))
    np.testing.assert_allclose(many.mean(axis=0), fc.mean, atol=0.1)
