"""The compiled complete + inverse graphs equal the numpy ones bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from crowdnav_geo.forecast import graphs_numpy
from crowdnav_geo.forecast.graphs_numba import MAX_PEDESTRIANS, load_graph_kernel
from crowdnav_geo.forecast.graphs_numpy import (
    complete_inverse_graphs,
    numpy_complete_inverse_graphs,
)


def scene(seed: int, batch: int, peds: int, *, padded: bool) -> tuple[np.ndarray, np.ndarray]:
    """Walking pedestrians on the data's 1 cm grid (equal displacements happen), some padded."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-8, 8, (batch, 1, peds, 2))
    steps = np.round(rng.normal(0.0, 0.3, (batch, 8, peds, 2)), 2)
    steps[:, :, : peds // 3] = steps[:, :, :1]  # a group walking in step: distance 0 pairs
    history = np.round(start + np.cumsum(steps, axis=1), 2).astype(np.float32)
    mask = np.ones((batch, peds), bool)
    if padded:
        mask[:, peds // 2 :: 3] = False
        history[~mask[:, None, :].repeat(8, axis=1)] = np.nan  # padding holds anything
    return history, mask


def test_kernel_is_installed():
    assert load_graph_kernel() is not None  # numba comes with .[all]: the fast path is tested


@pytest.mark.parametrize("kernel_on", ["displacements", "positions"])
@pytest.mark.parametrize(
    ("seed", "batch", "peds", "padded"),
    [(0, 1, 20, False), (1, 8, 20, True), (2, 3, 7, True), (3, 2, 1, False), (4, 1, 33, True)],
)
def test_compiled_graphs_equal_numpy_bit_for_bit(seed, batch, peds, padded, kernel_on):
    history, mask = scene(seed, batch, peds, padded=padded)
    fast = complete_inverse_graphs(history, mask, kernel_on)
    slow = numpy_complete_inverse_graphs(history, mask, kernel_on)
    assert fast.dtype == slow.dtype == np.float32 and fast.shape == slow.shape
    assert fast.tobytes() == slow.tobytes()  # bits (signs of zeros included), not closeness
    if not padded:
        assert complete_inverse_graphs(history, None, kernel_on).tobytes() == slow.tobytes()


def test_larger_scenes_take_the_numpy_path(monkeypatch):
    history, mask = scene(5, 1, MAX_PEDESTRIANS + 1, padded=False)
    calls = []
    original = graphs_numpy.numpy_complete_inverse_graphs
    monkeypatch.setattr(
        graphs_numpy,
        "numpy_complete_inverse_graphs",
        lambda *args: calls.append(1) or original(*args),
    )
    complete_inverse_graphs(history, mask)
    assert calls == [1]
