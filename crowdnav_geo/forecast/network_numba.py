"""The forecaster's inference network as one compiled call (numba).

In the environment loop the network sees one scene (or a few) of a few dozen pedestrians. Its
~25 torch operations then cost far more in dispatch than in arithmetic: about 230 us for 20
pedestrians, of which well under a tenth is multiply-adds. This kernel runs the same eval-mode
forward (BatchNorms folded, graph product, temporal conv, TXP-CNN, optional constant-velocity
residual) in one compiled pass per scene, and writes the Gaussian parameters (mu, sigma = exp,
rho = tanh) straight into the layout :func:`~crowdnav_geo.forecast.base.forecast_from_gaussians`
reads. It never reorders additions for speed (no fast-math), so its results do not depend on the
CPU's vector width; they differ from torch's by float32 rounding only (under 1e-6 m for the
shipped weights, ``tests/forecast/test_network_numba.py``), because torch's convolutions sum in
their own order.

:func:`compiled_network` returns None without numba; the caller then runs the torch network.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
import torch

from crowdnav_geo.compiled import compile_kernel
from crowdnav_geo.forecast.fused import FusedSTGCNN

#: Indices into the kernel's ``dims`` array.
_IN, _HIDDEN, _OBS, _PRED, _KERNEL, _LAYERS, _PERMUTE, _RESIDUAL = range(8)


def _network_kernel(
    steps: np.ndarray,
    adjacency: np.ndarray,
    mask: np.ndarray,
    weights: np.ndarray,
    dims: np.ndarray,
    cv_fraction: np.float32,
    mu: np.ndarray,
    sigma: np.ndarray,
    rho: np.ndarray,
) -> None:
    """Forward of every scene; the layouts are :func:`compiled_network`'s."""
    n_in, hidden, obs, pred = dims[_IN], dims[_HIDDEN], dims[_OBS], dims[_PRED]
    width, layers = dims[_KERNEL], dims[_LAYERS]
    permute, residual_cv = dims[_PERMUTE] != 0, dims[_RESIDUAL] != 0
    batch, peds = steps.shape[0], steps.shape[2]
    pad = (width - 1) // 2
    # Unpack the flat weights, in the order CompiledSTGCNN packs them.
    at = 0
    gcn_w = weights[at : at + hidden * n_in].reshape((hidden, n_in))
    at += hidden * n_in
    gcn_b = weights[at : at + hidden]
    gcn_shift = weights[at + hidden : at + 2 * hidden]
    act_in = weights[at + 2 * hidden : at + 3 * hidden]
    at += 3 * hidden
    tmp_w = weights[at : at + hidden * hidden * width].reshape((hidden, hidden, width))
    at += hidden * hidden * width
    tmp_b = weights[at : at + hidden]
    at += hidden
    res_w = weights[at : at + hidden * n_in].reshape((hidden, n_in))
    at += hidden * n_in
    res_b = weights[at : at + hidden]
    block_act = weights[at + hidden : at + 2 * hidden]
    at += 2 * hidden
    layer_start = at
    planes = (hidden + 2) * (peds + 2)
    h = np.empty((hidden, obs, peds), np.float32)
    x = np.empty((hidden, obs, peds), np.float32)
    features = np.empty((hidden, obs, peds), np.float32)
    columns = np.empty((obs, peds, peds), np.float32)
    channels = max(obs, pred)
    grid_a = np.zeros((channels, planes), np.float32)
    grid_b = np.zeros((channels, planes), np.float32)
    grid_c = np.zeros((channels, planes), np.float32)
    raw = np.empty((pred, hidden, peds), np.float32)
    values = np.empty(5, np.float32)  # one pedestrian's raw parameters at one step
    stride = peds + 2
    first = stride + 1  # the interior span of a padded plane: rows 1..hidden, from column 1
    span = (hidden - 1) * stride + peds
    for b in range(batch):
        keep = mask[b]
        # The two 1x1 convs of the displacements: the graph conv's, and the residual's (into x,
        # with the temporal conv's bias); then each step's A_t.
        for c in range(hidden):
            for t in range(obs):
                for v in range(peds):
                    total, residual = gcn_b[c], res_b[c]
                    for ci in range(n_in):
                        total += gcn_w[c, ci] * steps[b, t, v, ci]
                        residual += res_w[c, ci] * steps[b, t, v, ci]
                    features[c, t, v] = total
                    x[c, t, v] = tmp_b[c] + residual
        for t in range(obs):
            for v in range(peds):
                for u in range(peds):
                    columns[t, u, v] = adjacency[b, t, v, u]
        h[:] = 0.0
        for c in range(hidden):
            for t in range(obs):
                row = h[c, t]
                for u in range(peds):
                    f = features[c, t, u]
                    col = columns[t, u]
                    for v in range(peds):
                        row[v] += col[v] * f
                for v in range(peds):
                    value = row[v] + gcn_shift[c] if keep[v] else np.float32(0.0)
                    row[v] = value if value >= 0.0 else value * act_in[c]
        # Temporal conv (width x 1), added to the residual.
        for c in range(hidden):
            for ci in range(hidden):
                for k in range(width):
                    w = tmp_w[c, ci, k]
                    for t in range(max(0, pad - k), min(obs, obs + pad - k)):
                        source = h[ci, t + k - pad]
                        row = x[c, t]
                        for v in range(peds):
                            row[v] += w * source[v]
        # PReLU, masking and the swap to [T_obs, hidden, V] into padded planes.
        flat = x.reshape(hidden * obs * peds)
        for t in range(obs):
            plane = grid_a[t]
            for c in range(hidden):
                for v in range(peds):
                    if permute:
                        source_c = c
                        value = x[c, t, v]
                    else:  # reinterpret memory: element (t, c, v) of the [T, hidden, V] view
                        index = (t * hidden + c) * peds + v
                        source_c = index // (obs * peds)
                        value = flat[index]
                    value = value if value >= 0.0 else value * block_act[source_c]
                    plane[(c + 1) * stride + v + 1] = value if keep[v] else np.float32(0.0)
        # TXP-CNN: 3x3 convs over (hidden, V) with T_obs, then T_pred, channels.
        source, target, spare = grid_a[:obs], grid_b[:pred], grid_c[:pred]
        at = layer_start
        for layer in range(layers + 1):
            fan_in = obs if layer == 0 else pred
            weight = weights[at : at + pred * fan_in * 9].reshape((pred, fan_in, 3, 3))
            at += pred * fan_in * 9
            bias = weights[at : at + pred]
            at += pred
            for co in range(pred):  # 3x3, padding 1: nine shifted reads of each input plane
                out = target[co, first : first + span]
                start = bias[co]
                for q in range(span):
                    out[q] = start
                for ci in range(fan_in):
                    plane = source[ci]
                    s0 = plane[first - stride - 1 : first - stride - 1 + span]
                    s1 = plane[first - stride : first - stride + span]
                    s2 = plane[first - stride + 1 : first - stride + 1 + span]
                    s3 = plane[first - 1 : first - 1 + span]
                    s4 = plane[first : first + span]
                    s5 = plane[first + 1 : first + 1 + span]
                    s6 = plane[first + stride - 1 : first + stride - 1 + span]
                    s7 = plane[first + stride : first + stride + span]
                    s8 = plane[first + stride + 1 : first + stride + 1 + span]
                    k = weight[co, ci]
                    w0, w1, w2 = k[0, 0], k[0, 1], k[0, 2]
                    w3, w4, w5 = k[1, 0], k[1, 1], k[1, 2]
                    w6, w7, w8 = k[2, 0], k[2, 1], k[2, 2]
                    for q in range(span):
                        out[q] += (
                            w0 * s0[q] + w1 * s1[q] + w2 * s2[q]
                            + w3 * s3[q] + w4 * s4[q] + w5 * s5[q]
                            + w6 * s6[q] + w7 * s7[q] + w8 * s8[q]
                        )  # fmt: skip
            if layer < layers:
                slope = weights[at : at + pred]
                at += pred
                for c in range(pred):
                    out = target[c, first : first + span]
                    previous = source[c, first : first + span]
                    for q in range(span):
                        value = out[q]
                        value = value if value >= 0.0 else value * slope[c]
                        out[q] = value + previous[q] if layer > 0 else value
            for c in range(pred):  # zero the border columns inside the span, and masked columns
                plane = target[c]
                for r in range(1, hidden):
                    plane[r * stride + peds + 1] = 0.0
                    plane[(r + 1) * stride] = 0.0
                for v in range(peds):
                    if not keep[v]:
                        for r in range(1, hidden + 1):
                            plane[r * stride + v + 1] = 0.0
            if layer == 0:
                source, target, spare = target, spare, grid_a[:pred]
            else:
                source, target, spare = target, spare, source
        for p in range(pred):
            for c in range(hidden):
                for v in range(peds):
                    raw[p, c, v] = source[p, (c + 1) * stride + v + 1]
        # Swap back to [hidden, T_pred, V] and write the Gaussian parameters.
        raw_flat = raw.reshape(pred * hidden * peds)
        for p in range(pred):
            for v in range(peds):
                for c in range(5):
                    if permute:
                        values[c] = raw[p, c, v]
                    else:
                        values[c] = raw_flat[(c * pred + p) * peds + v]
                for c in range(2):
                    value = values[c]
                    if residual_cv:
                        value += cv_fraction * steps[b, obs - 1, v, c]
                    mu[b, p, v, c] = value
                    sigma[b, p, v, c] = np.exp(values[2 + c])
                rho[b, p, v] = np.tanh(values[4])


#: Kernel signature: steps [B, T, V, 2], adjacency [B, T, V, V], mask [B, V], flat weights,
#: int64 dims, cv fraction, then mu [B, 12, V, 2], sigma [B, 12, V, 2], rho [B, 12, V].
_SIGNATURE = (
    "void(float32[:, :, :, ::1], float32[:, :, :, ::1], boolean[:, ::1], float32[::1], "
    "int64[::1], float32, float32[:, :, :, ::1], float32[:, :, :, ::1], float32[:, :, ::1])"
)


@cache
def load_network_kernel() -> Callable[..., Any] | None:
    """The compiled forward (compiled once, cached on disk by numba), or None without numba."""
    return compile_kernel(_network_kernel, "forecast network", signature=_SIGNATURE)


def _expanded(slope: torch.Tensor, channels: int) -> np.ndarray:
    """A PReLU's slope(s) as one value per channel."""
    values = slope.detach().numpy().astype(np.float32).ravel()
    return np.broadcast_to(values, (channels,)) if values.size == 1 else values


class CompiledSTGCNN:
    """:class:`FusedSTGCNN`'s forward as one compiled call (weights copied when built).

    Args:
        fused: The folded network to copy.
        kernel: The compiled forward, from :func:`load_network_kernel`.
    """

    def __init__(self, fused: FusedSTGCNN, kernel: Callable[..., Any]) -> None:
        hidden, n_in = fused.gcn_weight.shape[:2]
        width = fused.temporal_weight.shape[2]
        obs = fused.txp[0][0].shape[1]
        pred = fused.out_weight.shape[0]
        parts: list[np.ndarray | torch.Tensor] = [
            fused.gcn_weight.reshape(hidden, n_in),
            fused.gcn_bias,
            fused.gcn_shift.reshape(hidden),
            _expanded(fused.act_in, hidden),
            fused.temporal_weight.reshape(hidden, hidden, width),
            fused.temporal_bias,
            fused.res_weight.reshape(hidden, n_in),
            fused.res_bias,
            _expanded(fused.block_act, hidden),
        ]
        for weight, bias, slope in fused.txp:
            parts += [weight, bias, _expanded(slope, pred)]
        parts += [fused.out_weight, fused.out_bias]
        self.weights = np.concatenate(
            [
                np.asarray(p.detach() if isinstance(p, torch.Tensor) else p, np.float32).ravel()
                for p in parts
            ]
        )
        layers = len(fused.txp)
        self.dims = np.array(
            [n_in, hidden, obs, pred, width, layers, fused.permute, fused.residual_cv], np.int64
        )
        self.cv_fraction = np.float32(fused.cv_fraction)
        self.pred_len = pred
        self._kernel = kernel

    def __call__(
        self, steps: np.ndarray, adjacency: np.ndarray, mask: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-step Gaussians of the future displacements.

        Args:
            steps: float32 [B, T_obs, V, 2] observed displacements [m] (step 0 is 0; padding 0).
            adjacency: float32 [B, T_obs, V, V] normalised graphs.
            mask: bool [B, V] real pedestrians.

        Returns:
            ``(mu [B, T_pred, V, 2] m, sigma [B, T_pred, V, 2] m, rho [B, T_pred, V])``, as
            :func:`~crowdnav_geo.forecast.gnn_forecaster.gaussian_parameters` of the network's
            output (masked-out pedestrians: mu 0, sigma 1, rho 0, as the torch network gives).
        """
        batch, _, peds, _ = steps.shape
        mu = np.empty((batch, self.pred_len, peds, 2), np.float32)
        sigma = np.empty_like(mu)
        rho = np.empty((batch, self.pred_len, peds), np.float32)
        self._kernel(
            np.ascontiguousarray(steps, np.float32),
            np.ascontiguousarray(adjacency, np.float32),
            np.ascontiguousarray(mask, bool),
            self.weights,
            self.dims,
            self.cv_fraction,
            mu,
            sigma,
            rho,
        )
        return mu, sigma, rho


def compiled_network(fused: FusedSTGCNN) -> CompiledSTGCNN | None:
    """``fused`` as a :class:`CompiledSTGCNN`; None without numba, or under 5 hidden channels."""
    if fused.gcn_weight.shape[0] < 5:
        return None
    kernel = load_network_kernel()
    return None if kernel is None else CompiledSTGCNN(fused, kernel)
