"""Model-ready tensors from a :class:`~crowdnav_geo.data.WindowSet`, and batches of them.

Windows are stored once as tensors; a batch is a set of window indices, trimmed to its own widest
window (pedestrians are left-aligned in every window). Bucketing by pedestrian count keeps that
padding small; graphs are built per batch without autograd.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from torch import Tensor

from crowdnav_geo.data import WindowSet
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs, step_displacements

Batching = Literal["bucket", "random"]


@dataclass(frozen=True)
class WindowTensors:
    """A split's windows as tensors.

    Attributes:
        obs_positions: float32 [W, 8, P, 2] absolute observed positions [m].
        pred_positions: float32 [W, 12, P, 2] absolute future positions [m].
        pred_steps: float32 [W, 12, P, 2] future per-step displacements [m].
        mask: bool [W, P].
        num_peds: int64 [W].
    """

    obs_positions: Tensor
    pred_positions: Tensor
    pred_steps: Tensor
    mask: Tensor
    num_peds: np.ndarray

    @classmethod
    def from_windows(cls, windows: WindowSet) -> WindowTensors:
        """Convert a window set."""
        return cls(
            obs_positions=torch.from_numpy(np.ascontiguousarray(windows.obs_positions)),
            pred_positions=torch.from_numpy(np.ascontiguousarray(windows.pred_positions)),
            pred_steps=torch.from_numpy(np.ascontiguousarray(windows.pred_displacements)),
            mask=torch.from_numpy(windows.mask.copy()),
            num_peds=windows.num_peds,
        )

    def __len__(self) -> int:
        return int(self.mask.shape[0])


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
    graph: GraphConfig,
    rotation: np.ndarray | None = None,
) -> Batch:
    """Assemble windows ``indices`` into a batch trimmed to its widest window.

    Args:
        data: The split's tensors.
        indices: int [N] window indices.
        graph: Which graph to build.
        rotation: Optional angles [N] [rad] to rotate each window about the origin (augmentation).
    """
    index = torch.from_numpy(np.asarray(indices, dtype=np.int64))
    width = max(int(data.num_peds[indices].max()), 1) if len(indices) else 1
    obs = data.obs_positions[index, :, :width]
    target = data.pred_steps[index, :, :width]
    mask = data.mask[index, :width]
    if rotation is not None:
        cos = torch.from_numpy(np.cos(rotation).astype(np.float32))[:, None, None]
        sin = torch.from_numpy(np.sin(rotation).astype(np.float32))[:, None, None]
        obs = _rotate(obs, cos, sin)
        target = _rotate(target, cos, sin)
    with torch.no_grad():
        graphs = build_graphs(obs, mask, graph)
        nodes = step_displacements(obs).permute(0, 3, 1, 2).contiguous()
    return Batch(nodes=nodes, graphs=graphs, target=target, mask=mask)


def _rotate(xy: Tensor, cos: Tensor, sin: Tensor) -> Tensor:
    x, y = xy[..., 0], xy[..., 1]
    return torch.stack([cos * x - sin * y, sin * x + cos * y], dim=-1)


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
            order directly (the reference's sampling).
    """
    order = np.arange(len(num_peds)) if rng is None else rng.permutation(len(num_peds))
    if batching == "bucket":
        order = order[np.argsort(num_peds[order], kind="stable")]
    batches = [order[i : i + batch_size] for i in range(0, len(order), batch_size)]
    if rng is not None and batching == "bucket":
        batches = [batches[i] for i in rng.permutation(len(batches))]
    return batches
