"""The loop variant: residual from constant velocity, the mean-ADE term, weight selection."""

import json
import warnings

import numpy as np
import pytest
import torch

from crowdnav_geo.config import apply_overrides
from crowdnav_geo.errors import CheckpointError, ConfigError
from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.fused import FusedSTGCNN
from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster, check_weights_fit
from crowdnav_geo.forecast.graphs import GraphConfig
from crowdnav_geo.forecast.loss import window_mean_ade, window_nll, window_objective
from crowdnav_geo.forecast.network import NetworkConfig, SocialSTGCNN
from crowdnav_geo.forecast.train import TrainConfig


def _zero_output(model: SocialSTGCNN) -> SocialSTGCNN:
    with torch.no_grad():
        model.tpcnn_ouput.weight.zero_()
        model.tpcnn_ouput.bias.zero_()
    return model.eval()


def _walkers(rng: np.random.Generator, peds: int = 4) -> np.ndarray:
    start = rng.uniform(-5, 5, (peds, 2))
    velocity = rng.uniform(-0.6, 0.6, (peds, 2))
    curve = rng.normal(0, 0.05, (8, peds, 2)).cumsum(0)
    return (start + np.arange(8)[:, None, None] * velocity + curve).astype(np.float32)


def test_untrained_residual_network_forecasts_constant_velocity() -> None:
    model = _zero_output(SocialSTGCNN(NetworkConfig(residual_cv=True)))
    history = _walkers(np.random.default_rng(0))
    ours = GNNForecaster.from_model(model, GraphConfig()).predict(history)
    cv = make_forecaster("constant_velocity").predict(history)
    np.testing.assert_allclose(ours.mean, cv.mean, atol=1e-5)


def test_untrained_half_cv_network_forecasts_half_the_velocity() -> None:
    model = _zero_output(SocialSTGCNN(NetworkConfig(residual_cv=True, cv_fraction=0.5)))
    history = _walkers(np.random.default_rng(2))
    mean = GNNForecaster.from_model(model, GraphConfig()).predict(history).mean
    half_step = 0.5 * (history[-1] - history[-2])
    expected = history[-1] + np.arange(1, 13)[:, None, None] * half_step
    np.testing.assert_allclose(mean, expected, atol=1e-5)


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5, float("nan")])
def test_cv_fraction_is_validated(bad: float) -> None:
    with pytest.raises(ValueError, match="cv_fraction"):
        NetworkConfig(residual_cv=True, cv_fraction=bad)


def test_cv_fraction_needs_the_residual() -> None:
    with pytest.raises(ValueError, match="needs residual_cv"):
        NetworkConfig(cv_fraction=0.5)
    with pytest.raises(ConfigError, match="needs residual_cv"):
        apply_overrides(TrainConfig(), {"network": {"cv_fraction": 0.5}}, where="--config")


def test_paper_network_is_unchanged_by_the_option() -> None:
    history = _walkers(np.random.default_rng(1))
    model = _zero_output(SocialSTGCNN(NetworkConfig()))
    mean = GNNForecaster.from_model(model, GraphConfig()).predict(history).mean
    # zero step means: the paper network stands still, it does not extrapolate
    np.testing.assert_allclose(mean, np.broadcast_to(history[-1], mean.shape), atol=1e-5)


@pytest.mark.parametrize("fraction", [1.0, 0.5])
def test_fused_residual_network_equals_the_module(fraction: float) -> None:
    generator = torch.Generator().manual_seed(3)
    config = NetworkConfig(residual_cv=True, cv_fraction=fraction)
    model = SocialSTGCNN(config, generator).eval()
    nodes = torch.randn(2, 2, 8, 5, generator=generator) * 0.3
    adjacency = torch.rand(2, 8, 5, 5, generator=generator)
    mask = torch.tensor([[True] * 5, [True, True, True, False, False]])
    nodes = nodes * mask[:, None, None, :]
    with torch.no_grad():
        expected = model(nodes, adjacency, mask)
    torch.testing.assert_close(FusedSTGCNN(model)(nodes, adjacency, mask), expected)


def test_mean_ade_matches_numpy_and_masks_padding() -> None:
    generator = torch.Generator().manual_seed(0)
    raw = torch.randn(3, 5, 12, 4, generator=generator)
    target = torch.randn(3, 12, 4, 2, generator=generator)
    mask = torch.tensor([[True] * 4, [True, False, False, False], [True, True, False, False]])
    got = window_mean_ade(raw, target, mask).numpy()
    mu = raw[:, :2].permute(0, 2, 3, 1).numpy()
    err = np.linalg.norm(np.cumsum(mu, 1) - np.cumsum(target.numpy(), 1), axis=-1)
    expected = [err[w][:, mask[w].numpy()].mean() for w in range(3)]
    np.testing.assert_allclose(got, expected, rtol=1e-5)
    objective = window_objective(raw, target, mask, 2.0)
    torch.testing.assert_close(objective, window_nll(raw, target, mask) + 2.0 * torch.tensor(got))


def test_mean_ade_weight_is_validated() -> None:
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="mean_ade_weight"):
            TrainConfig(mean_ade_weight=bad)


def _card_beside(tmp_path, **fields):
    weights = tmp_path / "weights.pt"
    weights.write_bytes(b"")
    (tmp_path / "card.json").write_text(json.dumps(fields))
    return weights


def test_weights_for_another_frame_period_are_refused(tmp_path) -> None:
    weights = _card_beside(tmp_path, frame_period=0.25, behavior="orca")
    with pytest.raises(CheckpointError, match=r"0\.25 s apart.*0\.4 s apart"):
        check_weights_fit(weights, "orca")


def test_weights_for_another_crowd_warn_naming_both(tmp_path) -> None:
    weights = _card_beside(tmp_path, frame_period=0.4, behavior="social_force")
    with pytest.warns(UserWarning, match="'social_force' crowds, used on 'orca'"):
        check_weights_fit(weights, "orca")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_weights_fit(weights, "social_force")


def test_a_pedestrian_that_re_entered_has_only_its_new_walk_as_history() -> None:
    from crowdnav_geo.envs.forecasting import current_presence, fill_history
    from crowdnav_geo.envs.metrics import frames_seen

    positions = np.zeros((8, 2, 2))
    positions[:, 0, 0] = np.arange(8) * 0.4  # walks along x the whole time
    positions[:3, 1] = [[50.0, 50.0]] * 3  # slot 1: far away, then gone for a frame,
    positions[4:, 1, 1] = np.arange(4) * 0.5  # then a new walk along y from the origin
    present = np.ones((8, 2), dtype=bool)
    present[3, 1] = False
    assert current_presence(present)[:4, 1].sum() == 0
    np.testing.assert_array_equal(frames_seen(present), [8, 4])
    filled, mask = fill_history(positions, present, "extrapolate")
    assert mask.all()
    # the old walk is gone: the new one is extrapolated backwards at its own velocity
    np.testing.assert_allclose(filled[:, 1, 1], (np.arange(8) - 4) * 0.5)
    np.testing.assert_allclose(filled[:, 1, 0], 0.0)


def test_oracle_holds_a_pedestrian_the_lookahead_parks() -> None:
    from crowdnav_geo.envs.forecasting import oracle_forecast

    future = np.zeros((12, 2, 2))
    future[:, 0, 0] = np.arange(12) * 0.5
    future[7:, 0] = [1.0e4, 0.0]  # leaves after frame 6
    future[:, 1, 1] = 1.0
    forecast = oracle_forecast(future, np.array([True, True]))
    np.testing.assert_allclose(forecast.mean[7:, 0], [[3.0, 0.0]] * 5)
    np.testing.assert_allclose(forecast.mean[:7, 0, 0], np.arange(7) * 0.5)
    np.testing.assert_allclose(forecast.mean[:, 1, 1], 1.0)
