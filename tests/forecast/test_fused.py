"""The BatchNorm-folded inference network equals the eval-mode network."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.fused import FusedSTGCNN
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs, step_displacements
from crowdnav_geo.forecast.network import NetworkConfig, SocialSTGCNN


def _trained_like(reshape: str, generator: torch.Generator) -> SocialSTGCNN:
    model = SocialSTGCNN(NetworkConfig(reshape=reshape), generator=generator)  # type: ignore[arg-type]
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.add_(0.1 * torch.randn(parameter.shape, generator=generator))
        for module in model.modules():
            if isinstance(module, torch.nn.BatchNorm2d):
                assert module.running_mean is not None and module.running_var is not None
                module.running_mean.normal_(0.0, 0.5, generator=generator)
                module.running_var.uniform_(0.5, 2.0, generator=generator)
    return model.eval()


@pytest.mark.parametrize("reshape", ["view", "permute"])
def test_fused_equals_module(reshape: str) -> None:
    generator = torch.Generator().manual_seed(3)
    model = _trained_like(reshape, generator)
    history = torch.randn(6, 8, 7, 2, generator=generator).cumsum(1)
    mask = torch.rand(6, 7, generator=generator) > 0.3
    mask[:, 0] = True
    history = history * mask[:, None, :, None]
    adjacency = build_graphs(history, mask, GraphConfig())
    nodes = step_displacements(history).permute(0, 3, 1, 2)
    fused = FusedSTGCNN(model)
    with torch.inference_mode():
        expected = model(nodes, adjacency, mask)
        torch.testing.assert_close(fused(nodes, adjacency, mask), expected, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(
            fused(nodes, adjacency, None), model(nodes, adjacency, None), atol=1e-5, rtol=1e-5
        )
        padded = fused(nodes, adjacency, mask).permute(0, 3, 1, 2)[~mask]
        assert (padded == 0).all()


def test_forecaster_rebuilds_fused_copy_after_weights_change() -> None:
    forecaster = make_forecaster("gnn")
    rng = np.random.default_rng(0)
    history = np.cumsum(rng.normal(0.0, 0.3, (8, 4, 2)), axis=0).astype(np.float32)
    mask = np.ones(4, dtype=bool)
    before = forecaster.predict(history, mask).mean
    model = forecaster.model  # type: ignore[attr-defined]
    with torch.no_grad():
        model.tpcnn_ouput.bias.add_(1.0)
    after = forecaster.predict(history, mask).mean
    assert not np.allclose(before, after)
    with torch.no_grad():
        model.tpcnn_ouput.bias.sub_(1.0)
    np.testing.assert_allclose(forecaster.predict(history, mask).mean, before, atol=1e-6)
