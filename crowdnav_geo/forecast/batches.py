"""Model-ready tensors from a :class:`~crowdnav_geo.data.WindowSet`, and batches of them.

Windows are stored once as tensors; a batch is a set of window indices, trimmed to its own widest
window (pedestrians are left-aligned in every window). Bucketing by pedestrian count keeps that
padding small; graphs are built once per split, without autograd.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from torch import Tensor

from crowdnav_geo.data import WindowSet
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs

Batching = Literal["bucket", "random", "random_chunked"]

#: ``random_chunked``: the fixed cost of one chunk's forward and backward pass, in padded
#: pedestrian slots (a chunk of n windows padded to V pedestrians costs about this + n V). Chosen
#: by timing 3 hotel epochs on this CPU: 1,000-3,000 gave 6.2-6.5 s against 8.4 s for the padded
#: ``random`` batches (and 3.3 s for ``bucket``); 200 gave 9.1 s (too many small calls).
CHUNK_OVERHEAD_SLOTS = 2000.0


@dataclass(frozen=True)
class WindowTensors:
    """A split's windows as tensors, with every window's graphs built once.

    Graphs depend only on distances and dot products, so they are invariant to the rotation
    augmentation and can be cached. They are stored grouped by pedestrian count (no padding).

    Attributes:
        obs_positions: float32 [W, 8, P, 2] absolute observed positions [m].
        obs_steps: float32 [W, 8, P, 2] observed per-step displacements [m] (step 0 is 0).
        pred_steps: float32 [W, 12, P, 2] future per-step displacements [m].
        mask: bool [W, P].
        num_peds: int64 [W].
        graph: The graph configuration the cache was built with.
        graphs_by_size: pedestrian count n -> [W_n, 8, n, n] normalised adjacency.
        slot_in_size: int64 [W] row of each window in its size group.
    """

    obs_positions: Tensor
    obs_steps: Tensor
    pred_steps: Tensor
    mask: Tensor
    num_peds: np.ndarray
    graph: GraphConfig
    graphs_by_size: dict[int, Tensor]
    slot_in_size: np.ndarray

    @classmethod
    def from_windows(cls, windows: WindowSet, graph: GraphConfig) -> WindowTensors:
        """Convert a window set and build its graphs."""
        obs = torch.from_numpy(np.ascontiguousarray(windows.obs_positions))
        mask = torch.from_numpy(windows.mask.copy())
        num_peds = windows.num_peds
        slot = np.zeros(len(num_peds), dtype=np.int64)
        graphs: dict[int, Tensor] = {}
        with torch.no_grad():
            for size in np.unique(num_peds):
                members = np.flatnonzero(num_peds == size)
                slot[members] = np.arange(len(members))
                n = int(size)
                index = torch.from_numpy(members)
                graphs[n] = build_graphs(obs[index, :, :n], mask[index, :n], graph)
        return cls(
            obs_positions=obs,
            obs_steps=torch.from_numpy(np.ascontiguousarray(windows.obs_displacements)),
            pred_steps=torch.from_numpy(np.ascontiguousarray(windows.pred_displacements)),
            mask=mask,
            num_peds=num_peds,
            graph=graph,
            graphs_by_size=graphs,
            slot_in_size=slot,
        )

    def __len__(self) -> int:
        return int(self.mask.shape[0])

    def graphs_of(self, indices: np.ndarray, width: int) -> Tensor:
        """[N, 8, width, width] cached graphs of windows ``indices``, zero-padded."""
        out = torch.zeros((len(indices), self.obs_positions.shape[1], width, width))
        sizes = self.num_peds[indices]
        for size in np.unique(sizes):
            rows = np.flatnonzero(sizes == size)
            n = int(size)
            cached = self.graphs_by_size[n][torch.from_numpy(self.slot_in_size[indices[rows]])]
            out[torch.from_numpy(rows), :, :n, :n] = cached
        return out


@dataclass(frozen=True)
class Batch:
    """Network inputs and targets of some windows.

    Attributes:
        nodes: [N, 2, 8, V] observed displacements [m].
        graphs: [N, 8, V, V] normalised adjacency.
        target: [N, 12, V, 2] true future displacements [m].
        mask: bool [N, V].
    """

    nodes: Tensor
    graphs: Tensor
    target: Tensor
    mask: Tensor


def make_batch(
    data: WindowTensors,
    indices: np.ndarray,
    rotation: np.ndarray | None = None,
    flip: np.ndarray | None = None,
    scale: np.ndarray | None = None,
) -> Batch:
    """Assemble windows ``indices`` into a batch trimmed to its widest window.

    Augmentations (each optional, one value per window) act on the observed and the future
    displacements alike: first a mirror y -> -y, then a rotation about the origin, then a
    scale. Mirror and rotation keep every distance and dot product, so the cached graphs stay
    valid; a scale changes kernel distances, so those windows' graphs are rebuilt from the
    scaled exact geometry (:func:`~crowdnav_geo.forecast.graphs.build_graphs`).

    Args:
        data: The split's tensors.
        indices: int [N] window indices.
        rotation: Angles [N] [rad] to rotate each window by.
        flip: bool [N]: mirror these windows (y -> -y).
        scale: Factors [N] (> 0) to scale each window by.
    """
    indices = np.asarray(indices, dtype=np.int64)
    index = torch.from_numpy(indices)
    width = max(int(data.num_peds[indices].max()), 1) if len(indices) else 1
    steps = data.obs_steps[index, :, :width]
    target = data.pred_steps[index, :, :width]
    mask = data.mask[index, :width]
    if flip is not None:
        sign = torch.from_numpy(np.where(flip, -1.0, 1.0).astype(np.float32))[:, None, None]
        steps, target = _mirror(steps, sign), _mirror(target, sign)
    if rotation is not None:
        cos = torch.from_numpy(np.cos(rotation).astype(np.float32))[:, None, None]
        sin = torch.from_numpy(np.sin(rotation).astype(np.float32))[:, None, None]
        steps = _rotate(steps, cos, sin)
        target = _rotate(target, cos, sin)
    if scale is None:
        graphs = data.graphs_of(indices, width)
    else:
        factor = torch.from_numpy(np.asarray(scale, dtype=np.float32))[:, None, None, None]
        steps, target = steps * factor, target * factor
        positions = data.obs_positions[index, :, :width]
        with torch.no_grad():
            graphs = build_graphs(
                positions, mask, data.graph, scale=torch.from_numpy(np.asarray(scale))
            )
    return Batch(
        nodes=steps.permute(0, 3, 1, 2).contiguous(),
        graphs=graphs,
        target=target,
        mask=mask,
    )


def _rotate(xy: Tensor, cos: Tensor, sin: Tensor) -> Tensor:
    x, y = xy[..., 0], xy[..., 1]
    return torch.stack([cos * x - sin * y, sin * x + cos * y], dim=-1)


def _mirror(xy: Tensor, sign: Tensor) -> Tensor:
    return torch.stack([xy[..., 0], sign * xy[..., 1]], dim=-1)


@dataclass(frozen=True)
class Augmentation:
    """Which random augmentations training applies (ours; the paper uses none).

    Attributes:
        rotation: Rotate every window by an angle uniform in [0, 2 pi).
        flip: Mirror every window (y -> -y) with probability 1/2.
        scale: Scale every window by a factor uniform in [1 - scale, 1 + scale]; 0 is off.
    """

    rotation: bool = False
    flip: bool = False
    scale: float = 0.0

    def draw(
        self, rng: np.random.Generator, count: int
    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """Per-window ``(rotation [rad], flip, scale)`` for :func:`make_batch` (None = off).

        Draws in that order from ``rng``, only for the augmentations that are on, so a
        rotation-only run draws exactly what it drew before flips and scales existed.
        """
        rotation = rng.uniform(0.0, 2 * np.pi, count) if self.rotation else None
        flip = rng.random(count) < 0.5 if self.flip else None
        scale = rng.uniform(1.0 - self.scale, 1.0 + self.scale, count) if self.scale else None
        return rotation, flip, scale


def batch_indices(
    num_peds: np.ndarray,
    batch_size: int,
    rng: np.random.Generator | None,
    batching: Batching = "bucket",
) -> list[np.ndarray]:
    """Split window indices into batches.

    Args:
        num_peds: int [W] pedestrians per window.
        batch_size: Windows per batch (the last one may be smaller).
        rng: Shuffles windows and batch order; None keeps the data order (evaluation).
        batching: ``bucket`` sorts the shuffled windows by pedestrian count before cutting them
            into batches (little padding; batch order shuffled); ``random`` cuts the shuffled
            order directly (the reference's sampling); ``random_chunked`` draws the same batches
            as ``random`` and orders each by pedestrian count (stable), for :func:`chunks`.
    """
    order = np.arange(len(num_peds)) if rng is None else rng.permutation(len(num_peds))
    if batching == "bucket":
        order = order[np.argsort(num_peds[order], kind="stable")]
    batches = [order[i : i + batch_size] for i in range(0, len(order), batch_size)]
    if rng is not None and batching == "bucket":
        batches = [batches[i] for i in rng.permutation(len(batches))]
    if batching == "random_chunked":
        batches = [b[np.argsort(num_peds[b], kind="stable")] for b in batches]
    return batches


def chunks(indices: np.ndarray, num_peds: np.ndarray) -> list[np.ndarray]:
    """Cut a batch sorted by pedestrian count into the runs that are cheapest to compute.

    With per-window BatchNorm statistics every window's output depends on that window alone, so
    a batch computed chunk by chunk (losses summed, in this order) has the loss, gradients and
    running statistics of the whole batch computed padded at once. The cut minimises the
    modelled cost, :data:`CHUNK_OVERHEAD_SLOTS` per chunk plus its padded slots (windows x the
    chunk's widest window), by dynamic programming over the sorted batch.

    Args:
        indices: int [N] window indices, sorted by pedestrian count.
        num_peds: int [W] pedestrians per window.
    """
    sizes = np.maximum(num_peds[indices], 1).astype(np.float64)
    n = len(sizes)
    best = np.zeros(n + 1)  # best[j]: cheapest cost of the first j windows
    cut = np.zeros(n + 1, dtype=np.int64)
    for j in range(1, n + 1):
        starts = np.arange(j)
        # a chunk [i, j) is padded to sizes[j - 1], its widest window (the batch is sorted)
        costs = best[:j] + CHUNK_OVERHEAD_SLOTS + (j - starts) * sizes[j - 1]
        cut[j] = int(np.argmin(costs))
        best[j] = costs[cut[j]]
    bounds = [n]
    while bounds[-1] > 0:
        bounds.append(int(cut[bounds[-1]]))
    bounds.reverse()
    return [indices[a:b] for a, b in itertools.pairwise(bounds)]
