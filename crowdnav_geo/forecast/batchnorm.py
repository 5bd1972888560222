"""BatchNorm that ignores padded pedestrians and can reproduce per-window statistics.

The Social-STGCNN reference trains on one window at a time, so in training each window is
normalised with its own mean and variance over (time, pedestrians), and the running statistics
are updated once per window. :class:`MaskedBatchNorm2d` does the same for a padded batch in one
call (``stats="window"``, the default): statistics per window over its real pedestrians only, and
running statistics equal to the reference's sequence of per-window updates in batch order, in
closed form. ``stats="batch"`` is the usual BatchNorm over all real entries of the batch.
In eval mode both use the running statistics, elementwise, so padding never matters.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor, nn

BatchStats = Literal["window", "batch"]


class MaskedBatchNorm2d(nn.BatchNorm2d):
    """``nn.BatchNorm2d`` over [N, C, T, V] with a pedestrian mask; same parameters and buffers.

    Args:
        num_features: Channels C.
        stats: ``window`` (per-window statistics, the reference) or ``batch``.
    """

    def __init__(self, num_features: int, stats: BatchStats = "window") -> None:
        super().__init__(num_features)
        if stats not in ("window", "batch"):
            raise ValueError(f"stats must be 'window' or 'batch', got {stats!r}")
        self.stats: BatchStats = stats

    def forward(self, x: Tensor, valid: Tensor | None = None) -> Tensor:
        """Normalise ``x`` [N, C, T, V]; ``valid`` float [N, 1, 1, V] is 1 for real pedestrians."""
        if not self.training:
            assert self.running_var is not None and self.running_mean is not None
            scale = self.weight * torch.rsqrt(self.running_var + self.eps)
            shift = self.bias - self.running_mean * scale
            out = x * scale[:, None, None] + shift[:, None, None]
            return out if valid is None else out * valid
        if valid is None:
            valid = torch.ones_like(x[:, :1, :1, :])
        dims = (2, 3) if self.stats == "window" else (0, 2, 3)
        count = (valid.sum(dims, keepdim=True) * x.shape[2]).clamp_min(1.0)  # [N or 1, 1, 1, 1]
        mean = (x * valid).sum(dims, keepdim=True) / count
        centred = (x - mean) * valid
        var = (centred * centred).sum(dims, keepdim=True) / count
        out = centred * torch.rsqrt(var + self.eps) * self.weight[:, None, None]
        out = (out + self.bias[:, None, None]) * valid
        self._update_running(mean, var, count)
        return out

    @torch.no_grad()
    def _update_running(self, mean: Tensor, var: Tensor, count: Tensor) -> None:
        """Apply the momentum updates of each window in turn (or one for the batch)."""
        momentum = 0.1 if self.momentum is None else self.momentum
        batch_mean = mean.reshape(-1, self.num_features)  # [N or 1, C]
        unbiased = (var * count / (count - 1).clamp_min(1.0)).reshape(-1, self.num_features)
        steps = batch_mean.shape[0]
        # After updates k = 0..n-1: r = (1-m)^n r0 + sum_k m (1-m)^(n-1-k) s_k.
        decay = (1.0 - momentum) ** torch.arange(
            steps - 1, -1, -1, dtype=mean.dtype, device=mean.device
        )
        keep = (1.0 - momentum) ** steps
        assert self.running_mean is not None and self.running_var is not None
        self.running_mean.mul_(keep).add_(momentum * (decay[:, None] * batch_mean).sum(0))
        self.running_var.mul_(keep).add_(momentum * (decay[:, None] * unbiased).sum(0))
        if self.num_batches_tracked is not None:
            self.num_batches_tracked.add_(steps)
