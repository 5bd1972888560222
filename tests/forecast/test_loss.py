"""The masked batched loss equals the reference's one-window-at-a-time accumulation."""

from __future__ import annotations

import math

import numpy as np
import torch

from crowdnav_geo.forecast.batches import WindowTensors, batch_indices, make_batch
from crowdnav_geo.forecast.graphs import GraphConfig
from crowdnav_geo.forecast.loss import MAX_NLL, batch_nll, step_nll
from crowdnav_geo.forecast.network import NetworkConfig, SocialSTGCNN
from tests.forecast.synthetic import synthetic_windows


def reference_nll(raw: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The reference formula for one window: raw [1, 5, T, V], target [T, V, 2]."""
    v = raw.permute(0, 2, 3, 1)[0]
    normx = target[..., 0] - v[..., 0]
    normy = target[..., 1] - v[..., 1]
    sx, sy, corr = torch.exp(v[..., 2]), torch.exp(v[..., 3]), torch.tanh(v[..., 4])
    z = (normx / sx) ** 2 + (normy / sy) ** 2 - 2 * corr * normx * normy / (sx * sy)
    neg_rho = 1 - corr**2
    density = torch.exp(-z / (2 * neg_rho)) / (2 * math.pi * sx * sy * torch.sqrt(neg_rho))
    return -torch.log(torch.clamp(density, min=1e-20)).mean()


def test_step_nll_matches_reference_formula_and_clamps() -> None:
    generator = torch.Generator().manual_seed(0)
    raw = torch.randn(1, 5, 12, 4, generator=generator)
    target = torch.randn(12, 4, 2, generator=generator)
    ours = step_nll(raw, target[None]).mean()
    torch.testing.assert_close(ours, reference_nll(raw, target), atol=1e-5, rtol=1e-5)
    far = torch.full((1, 12, 4, 2), 1e3)
    assert torch.all(step_nll(raw, far) == MAX_NLL)


def perturbed_model() -> SocialSTGCNN:
    """A seeded model with non-zero BatchNorm biases.

    With the default zero biases, a 2-pedestrian window's graph conv output is exactly
    antisymmetric, so BatchNorm outputs land on 0 +- rounding and PReLU's gradient (1 or a)
    depends on the rounding; moving the biases off 0 avoids that tie (it is not padding-related).
    """
    model = SocialSTGCNN(NetworkConfig(), torch.Generator().manual_seed(3))
    generator = torch.Generator().manual_seed(4)
    with torch.no_grad():
        for module in model.modules():
            if isinstance(module, torch.nn.BatchNorm2d):
                module.bias.copy_(torch.rand(module.bias.shape, generator=generator) - 0.5)
    return model.train()


def test_padded_batch_of_128_equals_mean_of_per_window_losses_and_grads() -> None:
    windows = synthetic_windows(np.random.default_rng(0), 128)
    data = WindowTensors.from_windows(windows, GraphConfig())
    indices = np.arange(128)

    batched_model = perturbed_model()
    batch = make_batch(data, indices)
    assert batch.mask.shape[1] == windows.max_peds and not bool(batch.mask.all())
    loss = batch_nll(batched_model(batch.nodes, batch.graphs, batch.mask), batch.target, batch.mask)
    loss.backward()

    single_model = perturbed_model()
    total = torch.zeros(())
    for w in indices:
        one = make_batch(data, np.array([w]))  # trimmed to its own pedestrians
        raw = single_model(one.nodes, one.graphs)
        total = total + reference_nll(raw, one.target[0])
    mean = total / len(indices)
    mean.backward()

    torch.testing.assert_close(loss, mean, atol=1e-5, rtol=1e-5)
    for (name, p_batched), p_single in zip(
        batched_model.named_parameters(), single_model.parameters(), strict=True
    ):
        assert p_batched.grad is not None and p_single.grad is not None
        torch.testing.assert_close(p_batched.grad, p_single.grad, atol=1e-5, rtol=1e-4, msg=name)
    for (name, b_batched), b_single in zip(
        batched_model.named_buffers(), single_model.buffers(), strict=True
    ):
        torch.testing.assert_close(b_batched, b_single, atol=1e-5, rtol=1e-5, msg=name)


def test_bucketing_covers_every_window_once_and_is_seeded() -> None:
    num_peds = np.random.default_rng(0).integers(2, 30, 500)
    a = batch_indices(num_peds, 128, np.random.default_rng(7))
    b = batch_indices(num_peds, 128, np.random.default_rng(7))
    c = batch_indices(num_peds, 128, np.random.default_rng(8))
    assert sorted(np.concatenate(a).tolist()) == list(range(500))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))
