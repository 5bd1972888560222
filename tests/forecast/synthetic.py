"""Tiny synthetic ETH/UCY-like windows for tests that must not need the data."""

from __future__ import annotations

import numpy as np

from crowdnav_geo.data import WindowSet


def synthetic_windows(rng: np.random.Generator, count: int, max_peds: int = 9) -> WindowSet:
    """``count`` windows of 2..max_peds walkers, left-aligned and zero-padded."""
    sizes = rng.integers(2, max_peds + 1, count)
    sizes[0] = max_peds
    positions = np.zeros((count, 20, max_peds, 2), dtype=np.float32)
    mask = np.zeros((count, max_peds), dtype=bool)
    for w, n in enumerate(sizes):
        start = rng.uniform(-6, 6, (1, n, 2))
        velocity = rng.normal(0, 0.4, (1, n, 2))
        noise = rng.normal(0, 0.05, (20, n, 2)).cumsum(axis=0)
        positions[w, :, :n] = start + velocity * np.arange(20)[:, None, None] + noise
        mask[w, :n] = True
    displacements = np.zeros_like(positions)
    displacements[:, 1:] = positions[:, 1:] - positions[:, :-1]
    displacements *= mask[:, None, :, None]
    ped_ids = np.where(mask, np.arange(max_peds)[None], -1)
    return WindowSet(
        positions=positions,
        displacements=displacements,
        mask=mask,
        ped_ids=ped_ids.astype(np.int64),
        frame_ids=np.tile(np.arange(20, dtype=np.int64) * 10, (count, 1)),
        recording_index=np.zeros(count, dtype=np.int64),
        recordings=("synthetic",),
    )
