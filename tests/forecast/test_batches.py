"""Training batches: rotation, flip and scale augmentation keep shapes, masks and graphs right."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast.batches import Augmentation, WindowTensors, make_batch
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs
from crowdnav_geo.forecast.train import TrainConfig, train
from tests.forecast.synthetic import synthetic_windows


@pytest.fixture(scope="module")
def data() -> WindowTensors:
    return WindowTensors.from_windows(
        synthetic_windows(np.random.default_rng(0), 12), GraphConfig()
    )


INDICES = np.array([0, 3, 5, 7])


def test_augmentations_keep_shapes_masks_and_padding(data: WindowTensors) -> None:
    plain = make_batch(data, INDICES)
    rng = np.random.default_rng(1)
    rotation, flip, scale = Augmentation(True, True, 0.2).draw(rng, len(INDICES))
    augmented = make_batch(data, INDICES, rotation, flip, scale)
    for name in ("nodes", "graphs", "target", "mask"):
        assert getattr(augmented, name).shape == getattr(plain, name).shape, name
    assert torch.equal(augmented.mask, plain.mask)
    padding = ~plain.mask
    assert (
        float(augmented.nodes.permute(0, 2, 3, 1)[padding[:, None].expand(-1, 8, -1)].abs().max())
        == 0
    )
    assert float(augmented.target[padding[:, None].expand(-1, 12, -1)].abs().max()) == 0
    assert (
        float(
            augmented.graphs[padding[:, None, :, None].expand(-1, 8, -1, plain.mask.shape[1])]
            .abs()
            .max()
        )
        == 0
    )
    assert not torch.allclose(augmented.target, plain.target)


def test_flip_mirrors_y_and_keeps_graphs(data: WindowTensors) -> None:
    plain = make_batch(data, INDICES)
    flip = np.array([True, False, True, False])
    flipped = make_batch(data, INDICES, flip=flip)
    sign = torch.tensor([-1.0, 1.0, -1.0, 1.0])[:, None, None]
    torch.testing.assert_close(flipped.target[..., 1], plain.target[..., 1] * sign)
    torch.testing.assert_close(flipped.target[..., 0], plain.target[..., 0])
    torch.testing.assert_close(flipped.nodes[:, 1], plain.nodes[:, 1] * sign)
    # A mirror keeps distances and dot products: the cached graphs are those of the mirrored scene.
    mirrored = data.obs_positions[torch.from_numpy(INDICES)].clone()
    mirrored[..., 1] *= torch.tensor([-1.0, 1.0, -1.0, 1.0])[:, None, None]
    width = plain.mask.shape[1]
    rebuilt = build_graphs(mirrored[:, :, :width], plain.mask, data.graph)
    torch.testing.assert_close(flipped.graphs, rebuilt, atol=1e-6, rtol=0)


def test_scale_scales_displacements_and_rebuilds_graphs(data: WindowTensors) -> None:
    plain = make_batch(data, INDICES)
    scale = np.array([0.8, 1.0, 1.2, 1.1])
    scaled = make_batch(data, INDICES, scale=scale)
    factor = torch.tensor(scale, dtype=torch.float32)[:, None, None, None]
    torch.testing.assert_close(scaled.target, plain.target * factor)
    torch.testing.assert_close(scaled.graphs[1], plain.graphs[1], atol=1e-6, rtol=0)  # x1.0
    assert not torch.allclose(scaled.graphs[0], plain.graphs[0], atol=1e-3)  # 1/d kernels change
    unit = make_batch(data, INDICES, scale=np.ones(4))
    torch.testing.assert_close(unit.graphs, plain.graphs, atol=1e-6, rtol=0)


def test_augmentation_draws_are_seeded_and_rotation_only_is_unchanged() -> None:
    a = Augmentation(True, True, 0.2).draw(np.random.default_rng(4), 6)
    b = Augmentation(True, True, 0.2).draw(np.random.default_rng(4), 6)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[1] is not None and a[1].dtype == bool
    assert a[2] is not None and ((a[2] >= 0.8) & (a[2] <= 1.2)).all()
    rotation_only = Augmentation(rotation=True).draw(np.random.default_rng(4), 6)
    np.testing.assert_array_equal(
        rotation_only[0], np.random.default_rng(4).uniform(0.0, 2 * np.pi, 6)
    )
    assert rotation_only[1] is None and rotation_only[2] is None
    assert Augmentation().draw(np.random.default_rng(4), 6) == (None, None, None)


def test_augmented_training_is_deterministic() -> None:
    windows = synthetic_windows(np.random.default_rng(5), 16)
    config = TrainConfig(epochs=1, batch_size=8, flip_augment=True, scale_augment=0.2)
    first = train(config, windows, windows, progress=False)
    second = train(config, windows, windows, progress=False)
    assert first.history[0]["train_loss"] == second.history[0]["train_loss"]
    plain = train(TrainConfig(epochs=1, batch_size=8), windows, windows, progress=False)
    assert plain.history[0]["train_loss"] != first.history[0]["train_loss"]
    with pytest.raises(ConfigError, match="scale_augment"):
        TrainConfig(scale_augment=1.5)


def test_chunked_random_batches_equal_one_padded_batch(monkeypatch: pytest.MonkeyPatch) -> None:
    from crowdnav_geo.forecast import batches
    from crowdnav_geo.forecast.batches import batch_indices, chunks
    from crowdnav_geo.forecast.loss import window_objective
    from crowdnav_geo.forecast.network import NetworkConfig, SocialSTGCNN

    windows = synthetic_windows(np.random.default_rng(3), 40, max_peds=12)
    tensors = WindowTensors.from_windows(windows, GraphConfig())
    rng = np.random.default_rng(0)
    indices = batch_indices(tensors.num_peds, 32, rng, "random_chunked")[0]
    sizes = tensors.num_peds[indices]
    assert (np.diff(sizes) >= 0).all()  # the batch is ordered by pedestrian count
    assert len(chunks(indices, tensors.num_peds)) == 1  # tiny windows: one call is cheapest
    monkeypatch.setattr(batches, "CHUNK_OVERHEAD_SLOTS", 2.0)  # cheap calls: many chunks
    parts = chunks(indices, tensors.num_peds)
    assert len(parts) > 2 and np.array_equal(np.concatenate(parts), indices)
    padded_slots = sum(len(p) * int(tensors.num_peds[p].max()) for p in parts)
    assert padded_slots < len(indices) * int(sizes.max())  # less padding than one batch

    def run(groups: list[np.ndarray]) -> tuple[float, list[torch.Tensor], list[torch.Tensor]]:
        model = SocialSTGCNN(NetworkConfig(), torch.Generator().manual_seed(0))
        model.train()
        total = 0.0
        for group in groups:
            batch = make_batch(tensors, group)
            raw = model(batch.nodes, batch.graphs, batch.mask)
            loss = window_objective(raw, batch.target, batch.mask, 0.0).sum() / len(indices)
            loss.backward()
            total += float(loss.detach())
        grads = [p.grad.clone() for p in model.parameters() if p.grad is not None]
        return total, grads, [b.clone() for b in model.buffers()]

    padded, chunked = run([indices]), run(parts)
    assert chunked[0] == pytest.approx(padded[0], rel=1e-5)
    for a, b in zip(padded[1] + padded[2], chunked[1] + chunked[2], strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


def test_chunked_batching_needs_per_window_statistics() -> None:
    from crowdnav_geo.forecast.network import NetworkConfig

    TrainConfig(batching="random_chunked")
    with pytest.raises(ConfigError, match="batch_stats"):
        TrainConfig(batching="random_chunked", network=NetworkConfig(batch_stats="batch"))
