"""Bivariate Gaussian negative log-likelihood over padded batches of windows.

The network's 5 outputs per step are mu_x, mu_y, log sigma_x, log sigma_y and atanh rho of the
step's displacement (sigma = exp(raw), rho = tanh(raw)). Like the reference, a window's loss is the
mean NLL over its steps and pedestrians, the density is clamped at 1e-20 (NLL <= 46.05) and a
batch's loss is the mean of its windows' losses, so a padded batch gives exactly the loss and
gradients of the reference's one-window-at-a-time accumulation.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

#: -log(1e-20): the reference clamps the density at 1e-20.
MAX_NLL = -math.log(1e-20)
_LOG_2PI = math.log(2.0 * math.pi)


def gaussian_parameters(raw: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Split raw outputs into Gaussian parameters.

    Args:
        raw: [N, 5, T, V] network output.

    Returns:
        ``(mu [N, T, V, 2] m, sigma [N, T, V, 2] m, rho [N, T, V])``.
    """
    out = raw.permute(0, 2, 3, 1)
    return out[..., 0:2], torch.exp(out[..., 2:4]), torch.tanh(out[..., 4])


def step_nll(raw: Tensor, target: Tensor) -> Tensor:
    """Per-step NLL of the target displacements, clamped at :data:`MAX_NLL`.

    Uses log-space identities (log(1 - tanh^2 r) = 2 log sech r) so a saturated rho stays finite.

    Args:
        raw: [N, 5, T, V] network output.
        target: [N, T, V, 2] true displacements [m].

    Returns:
        [N, T, V] negative log-likelihood [nats].
    """
    out = raw.permute(0, 2, 3, 1)
    log_sx, log_sy, r = out[..., 2], out[..., 3], out[..., 4]
    rho = torch.tanh(r)
    dx = (target[..., 0] - out[..., 0]) * torch.exp(-log_sx)
    dy = (target[..., 1] - out[..., 1]) * torch.exp(-log_sy)
    z = dx * dx + dy * dy - 2.0 * rho * dx * dy
    abs_r = r.abs()
    log_one_minus_rho2 = 2.0 * (math.log(2.0) - abs_r - torch.log1p(torch.exp(-2.0 * abs_r)))
    nll = _LOG_2PI + log_sx + log_sy + 0.5 * log_one_minus_rho2
    nll = nll + 0.5 * z * torch.exp(-log_one_minus_rho2)
    return torch.clamp(nll, max=MAX_NLL)


def _window_mean(values: Tensor, mask: Tensor) -> Tensor:
    """Mean of ``values`` [N, T, V] over steps and real pedestrians (``mask`` [N, V]) -> [N]."""
    weights = mask[:, None, :].to(values.dtype)
    counts = (weights.sum((1, 2)) * values.shape[1]).clamp_min(1.0)
    return (values * weights).sum((1, 2)) / counts


def window_nll(raw: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean NLL of each window over its steps and real pedestrians.

    Args:
        raw: [N, 5, T, V] network output.
        target: [N, T, V, 2] true displacements [m].
        mask: bool [N, V].

    Returns:
        [N] per-window loss.
    """
    return _window_mean(step_nll(raw, target), mask)


def batch_nll(raw: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean of :func:`window_nll` over the batch (a scalar)."""
    return window_nll(raw, target, mask).mean()


def window_mean_ade(raw: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean-forecast ADE of each window: the L2 error of the cumulated step means.

    Args:
        raw: [N, 5, T, V] network output.
        target: [N, T, V, 2] true displacements [m].
        mask: bool [N, V].

    Returns:
        [N] mean over steps and real pedestrians of ``|sum_{s<=t} (mu_s - d_s)|`` [m].
    """
    error = torch.cumsum(raw[:, 0:2].permute(0, 2, 3, 1) - target, dim=1)
    distance = torch.sqrt((error * error).sum(-1) + 1e-12)  # [N, T, V]; eps: finite gradient at 0
    return _window_mean(distance, mask)


def window_objective(raw: Tensor, target: Tensor, mask: Tensor, mean_ade_weight: float) -> Tensor:
    """Per-window training objective: NLL plus ``mean_ade_weight`` x mean-forecast ADE.

    Args:
        raw: [N, 5, T, V] network output.
        target: [N, T, V, 2] true displacements [m].
        mask: bool [N, V].
        mean_ade_weight: Weight of :func:`window_mean_ade` [nats per m]; 0 is the paper's loss.

    Returns:
        [N] per-window loss.
    """
    loss = window_nll(raw, target, mask)
    if mean_ade_weight:
        loss = loss + mean_ade_weight * window_mean_ade(raw, target, mask)
    return loss
