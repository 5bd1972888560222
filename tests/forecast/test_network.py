"""Social-STGCNN network: parameter counts, padding invariance, reshape options, BatchNorm."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from crowdnav_geo.forecast.batchnorm import MaskedBatchNorm2d
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs, step_displacements
from crowdnav_geo.forecast.network import (
    REFERENCE_PARAMETER_COUNT,
    USED_PARAMETER_COUNT,
    NetworkConfig,
    SocialSTGCNN,
    count_parameters,
    reference_parameter_count,
)


def make_model(seed: int = 0, **options: object) -> SocialSTGCNN:
    return SocialSTGCNN(NetworkConfig(**options), torch.Generator().manual_seed(seed))  # type: ignore[arg-type]


def random_windows(seed: int, sizes: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
    rng = np.random.default_rng(seed)
    width = max(sizes)
    positions = np.zeros((len(sizes), 8, width, 2), dtype=np.float32)
    mask = np.zeros((len(sizes), width), dtype=bool)
    for b, n in enumerate(sizes):
        start = rng.uniform(-5, 5, (1, n, 2))
        positions[b, :, :n] = start + rng.normal(0, 0.3, (8, n, 2)).cumsum(axis=0)
        mask[b, :n] = True
    return torch.from_numpy(positions), torch.from_numpy(mask)


def inputs(positions: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    nodes = step_displacements(positions).permute(0, 3, 1, 2).contiguous()
    return nodes, build_graphs(positions, mask, GraphConfig())


def test_parameter_counts_both_ways() -> None:
    model = make_model()
    assert count_parameters(model) == USED_PARAMETER_COUNT == 6254
    assert reference_parameter_count(model) == REFERENCE_PARAMETER_COUNT == 7563


def test_same_seed_same_weights_different_seed_different() -> None:
    a, b, c = make_model(1), make_model(1), make_model(2)
    for (key, pa), pb in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(pa, pb), key
    assert not torch.equal(a.tpcnns[0].weight, c.tpcnns[0].weight)


@pytest.mark.parametrize("reshape", ["view", "permute"])
def test_batched_padded_forward_equals_per_window(reshape: str) -> None:
    model = make_model(reshape=reshape).eval()
    sizes = [3, 1, 6, 2]
    positions, mask = random_windows(0, sizes)
    nodes, graphs = inputs(positions, mask)
    with torch.no_grad():
        batched = model(nodes, graphs, mask)
        for b, n in enumerate(sizes):
            single = model(nodes[b : b + 1, :, :, :n], graphs[b : b + 1, :, :n, :n])
            torch.testing.assert_close(batched[b : b + 1, :, :, :n], single, atol=1e-5, rtol=1e-5)
            assert torch.all(batched[b, :, :, n:] == 0)


def test_view_and_permute_differ() -> None:
    positions, mask = random_windows(1, [4])
    nodes, graphs = inputs(positions, mask)
    with torch.no_grad():
        view = make_model(reshape="view").eval()(nodes, graphs, mask)
        permute = make_model(reshape="permute").eval()(nodes, graphs, mask)
    assert view.shape == permute.shape == (1, 5, 12, 4)
    assert not torch.allclose(view, permute)


def test_window_batchnorm_matches_torch_batchnorm_one_window_at_a_time() -> None:
    torch.manual_seed(0)
    ours = MaskedBatchNorm2d(5, "window").train()
    reference = nn.BatchNorm2d(5).train()
    sizes = [4, 2, 7]
    x = torch.randn(3, 5, 8, 7)
    valid = torch.zeros(3, 1, 1, 7)
    for b, n in enumerate(sizes):
        valid[b, ..., :n] = 1
    x = x * valid
    out = ours(x, valid)
    for b, n in enumerate(sizes):
        expected = reference(x[b : b + 1, :, :, :n])
        torch.testing.assert_close(out[b : b + 1, :, :, :n], expected, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(ours.running_mean, reference.running_mean)
    torch.testing.assert_close(ours.running_var, reference.running_var)
    assert int(ours.num_batches_tracked) == int(reference.num_batches_tracked) == 3
    ours.eval()
    reference.eval()
    torch.testing.assert_close(ours(x[:1, ..., :4]), reference(x[:1, ..., :4]))


def test_batch_statistics_ignore_padding() -> None:
    ours = MaskedBatchNorm2d(2, "batch").train()
    x = torch.randn(2, 2, 8, 3)
    valid = torch.tensor([1.0, 1.0, 0.0]).reshape(1, 1, 1, 3).expand(2, 1, 1, 3)
    padded = ours(x * valid + (1 - valid) * 1e6, valid)  # garbage in padding must not leak
    plain = nn.BatchNorm2d(2).train()(x[..., :2])
    torch.testing.assert_close(padded[..., :2], plain, atol=1e-5, rtol=1e-5)
