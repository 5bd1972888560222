"""The compiled inference network equals the torch network to float32 rounding."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.fused import FusedSTGCNN
from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster, gaussian_parameters
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs, step_displacements
from crowdnav_geo.forecast.network import NetworkConfig, SocialSTGCNN
from crowdnav_geo.forecast.network_numba import CompiledSTGCNN, compiled_network

CONFIGS = {
    "view": NetworkConfig(),
    "permute": NetworkConfig(reshape="permute"),
    "residual half of cv": NetworkConfig(residual_cv=True, cv_fraction=0.5),
    "temporal kernel 5": NetworkConfig(temporal_kernel=5),
    "one residual txp": NetworkConfig(num_residual_txp=1),
}


def _perturbed(config: NetworkConfig, seed: int) -> SocialSTGCNN:
    """A network with random weights, PReLU slopes and BatchNorm statistics (eval mode)."""
    generator = torch.Generator().manual_seed(seed)
    model = SocialSTGCNN(config, generator=generator)
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.add_(0.2 * torch.randn(parameter.shape, generator=generator))
        for buffer_name, buffer in model.named_buffers():
            if buffer_name.endswith("running_mean"):
                buffer.normal_(0.0, 0.3, generator=generator)
            elif buffer_name.endswith("running_var"):
                buffer.uniform_(0.5, 1.5, generator=generator)
    return model.eval()


def _per_channel_slopes(model: SocialSTGCNN, seed: int) -> SocialSTGCNN:
    """The same network with one random PReLU slope per channel (the compiled copy supports it)."""
    generator = torch.Generator().manual_seed(seed)
    block = model.st_gcns[0]
    hidden, pred = model.config.out_channels, model.config.pred_len

    def slopes(channels: int) -> torch.nn.PReLU:
        prelu = torch.nn.PReLU(channels)
        with torch.no_grad():
            prelu.weight.copy_(torch.rand(channels, generator=generator))
        return prelu

    block.tcn[1] = slopes(hidden)
    block.prelu = slopes(hidden)
    model.prelus = torch.nn.ModuleList([slopes(pred) for _ in model.prelus])
    return model.eval()


def _compiled(model: SocialSTGCNN) -> CompiledSTGCNN:
    compiled = compiled_network(FusedSTGCNN(model))
    assert compiled is not None, "numba is installed with the test extras; it must compile"
    return compiled


def _scenes(batch: int, peds: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    history = torch.randn(batch, 8, peds, 2, generator=generator).mul(0.3).cumsum(1)
    mask = torch.rand(batch, peds, generator=generator) > 0.3
    mask[:, 0] = True
    return history * mask[:, None, :, None], mask


@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("masked", [False, True])
@pytest.mark.parametrize("per_channel", [False, True])
def test_compiled_equals_torch_network(name: str, masked: bool, per_channel: bool) -> None:
    model = _perturbed(CONFIGS[name], seed=len(name))
    if per_channel:
        model = _per_channel_slopes(model, seed=len(name))
    history, mask = _scenes(batch=4, peds=9, seed=7)
    if not masked:
        mask = torch.ones_like(mask)
        history, _ = _scenes(batch=4, peds=9, seed=7)
    steps = step_displacements(history)
    adjacency = build_graphs(history, mask, GraphConfig())
    with torch.inference_mode():
        expected = gaussian_parameters(model(steps.permute(0, 3, 1, 2), adjacency, mask))
    got = _compiled(model)(steps.numpy(), adjacency.numpy(), mask.numpy())
    mu, sigma, rho = got
    # Random weights give raw outputs up to ~20, so float32 rounding reaches ~1e-5 of the largest
    # value; sigma is compared through its log (the raw output).
    for value, reference in (
        (mu, expected[0]),
        (np.log(sigma), expected[1].log()),
        (rho, expected[2]),
    ):
        scale = max(1.0, float(reference.abs().max()))
        np.testing.assert_allclose(value, reference.numpy(), rtol=0, atol=1e-5 * scale)
    absent = ~mask.numpy()
    assert absent.any() == masked
    assert (mu.transpose(0, 2, 1, 3)[absent] == 0).all()
    assert (sigma.transpose(0, 2, 1, 3)[absent] == 1).all()
    assert (rho.transpose(0, 2, 1)[absent] == 0).all()


def test_scene_in_a_batch_equals_the_scene_alone() -> None:
    """Each scene is computed on its own: batching does not change a single bit."""
    model = _perturbed(CONFIGS["view"], seed=3)
    history, mask = _scenes(batch=5, peds=6, seed=11)
    steps = step_displacements(history).numpy()
    adjacency = build_graphs(history, mask, GraphConfig()).numpy()
    compiled = _compiled(model)
    batched = compiled(steps, adjacency, mask.numpy())
    for scene in range(5):
        alone = compiled(
            steps[scene : scene + 1], adjacency[scene : scene + 1], mask[scene : scene + 1].numpy()
        )
        for value, single in zip(batched, alone, strict=True):
            assert np.array_equal(value[scene : scene + 1], single)


@pytest.mark.parametrize("name", ["gnn", "gnn_paper"])
@pytest.mark.parametrize("peds", [1, 5, 20, 40])
def test_shipped_forecasters_agree_with_the_torch_path(
    name: str, peds: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    forecaster = make_forecaster(name)
    assert isinstance(forecaster, GNNForecaster)
    assert forecaster.compiled_model() is not None
    rng = np.random.default_rng(peds)
    history = np.cumsum(rng.normal(0.0, 0.4, (3, 8, peds, 2)), axis=1).astype(np.float32)
    mask = rng.random((3, peds)) > 0.25
    mask[:, 0] = True
    for scene_mask in (np.ones_like(mask), mask):
        compiled = forecaster.predict(history, scene_mask)
        with monkeypatch.context() as patch:
            patch.setattr(forecaster, "compiled_network", False)
            reference = forecaster.predict(history, scene_mask)
        np.testing.assert_allclose(compiled.mean, reference.mean, atol=1e-5)
        np.testing.assert_allclose(compiled.cov, reference.cov, atol=1e-6, rtol=1e-4)
        assert not np.array_equal(compiled.mean, np.zeros_like(compiled.mean))


def test_large_calls_run_the_torch_network(monkeypatch: pytest.MonkeyPatch) -> None:
    forecaster = make_forecaster("gnn")
    rng = np.random.default_rng(5)
    history = np.cumsum(rng.normal(0.0, 0.4, (4, 8, 6, 2)), axis=1).astype(np.float32)
    compiled = forecaster.predict(history).mean
    monkeypatch.setattr(forecaster, "compiled_network", False)
    torch_path = forecaster.predict(history).mean
    assert not np.array_equal(compiled, torch_path)  # the two sum in different orders
    monkeypatch.setattr(forecaster, "compiled_network", True)
    monkeypatch.setattr(forecaster, "compiled_max_slots", 4 * 6 - 1)
    assert np.array_equal(forecaster.predict(history).mean, torch_path)
    monkeypatch.setattr(forecaster, "compiled_max_slots", 4 * 6)
    assert np.array_equal(forecaster.predict(history).mean, compiled)
