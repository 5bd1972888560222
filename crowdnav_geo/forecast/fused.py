"""An inference-only Social-STGCNN with its eval-mode BatchNorms folded into the convolutions.

The environment calls the forecaster every step, where Python and dispatch overhead dominate this
small network. :class:`FusedSTGCNN` computes exactly what an eval-mode :class:`SocialSTGCNN`
computes, with fewer operations: each BatchNorm in eval mode is a per-channel affine map, so it
folds into the convolution before it (and through the graph product, which is linear and acts
per channel). It copies the weights when built: rebuild it after the weights change.
"""

from __future__ import annotations

from typing import TypeVar

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from crowdnav_geo.forecast.batchnorm import MaskedBatchNorm2d
from crowdnav_geo.forecast.network import SocialSTGCNN, STGCNBlock, add_constant_velocity

M = TypeVar("M", bound=nn.Module)


def _as(module: object, kind: type[M]) -> M:
    if not isinstance(module, kind):
        raise TypeError(f"expected {kind.__name__}, found {type(module).__name__}")
    return module


def _bn_affine(norm: MaskedBatchNorm2d) -> tuple[Tensor, Tensor]:
    """(scale [C], shift [C]) of an eval-mode BatchNorm: y = x * scale + shift."""
    assert norm.running_var is not None and norm.running_mean is not None
    scale = norm.weight * torch.rsqrt(norm.running_var + norm.eps)
    return scale, norm.bias - norm.running_mean * scale


def _fold(conv: nn.Conv2d, scale: Tensor, shift: Tensor) -> tuple[Tensor, Tensor]:
    """Weights and bias of ``BatchNorm(conv(x))`` as one convolution."""
    assert conv.bias is not None
    weight = conv.weight * scale[:, None, None, None]
    return weight.contiguous(), conv.bias * scale + shift


class FusedSTGCNN:
    """Eval-mode forward of a :class:`SocialSTGCNN`, BatchNorms folded, no autograd.

    Args:
        model: The network to copy (its current weights and running statistics).
    """

    def __init__(self, model: SocialSTGCNN) -> None:
        with torch.no_grad():
            block = _as(model.st_gcns[0], STGCNBlock)
            norm_in = _as(block.tcn[0], MaskedBatchNorm2d)
            act = _as(block.tcn[1], nn.PReLU)
            temporal = _as(block.tcn[2], nn.Conv2d)
            norm_out = _as(block.tcn[3], MaskedBatchNorm2d)
            res_conv = _as(block.residual[0], nn.Conv2d)
            res_norm = _as(block.residual[1], MaskedBatchNorm2d)
            scale_in, shift_in = _bn_affine(norm_in)
            gcn_conv = block.gcn.conv
            assert gcn_conv.bias is not None
            # BN(A (W x + b)) = A ((s W) x + s b) + shift, since A mixes nodes, not channels.
            self.gcn_weight = (gcn_conv.weight * scale_in[:, None, None, None]).contiguous()
            self.gcn_bias = gcn_conv.bias * scale_in
            self.gcn_shift = shift_in[None, :, None, None].clone()
            self.act_in = act.weight.detach().clone()
            self.temporal_weight, self.temporal_bias = _fold(temporal, *_bn_affine(norm_out))
            self.temporal_padding = temporal.padding
            self.res_weight, self.res_bias = _fold(res_conv, *_bn_affine(res_norm))
            self.block_act = block.prelu.weight.detach().clone()
            self.txp = []
            for conv_module, prelu_module in zip(model.tpcnns, model.prelus, strict=True):
                conv, prelu = _as(conv_module, nn.Conv2d), _as(prelu_module, nn.PReLU)
                assert conv.bias is not None
                weights = (conv.weight.detach().clone(), conv.bias.detach().clone())
                self.txp.append((*weights, prelu.weight.detach().clone()))
            out = model.tpcnn_ouput
            assert out.bias is not None
            self.out_weight, self.out_bias = out.weight.detach().clone(), out.bias.detach().clone()
        self.permute = model.config.reshape == "permute"
        self.residual_cv = model.config.residual_cv
        self.cv_fraction = model.config.cv_fraction

    def _swap(self, x: Tensor) -> Tensor:
        n, a, b, v = x.shape
        if self.permute:
            return x.permute(0, 2, 1, 3).contiguous()
        return x.reshape(n, b, a, v)

    def __call__(self, nodes: Tensor, adjacency: Tensor, mask: Tensor | None = None) -> Tensor:
        """Same contract as :meth:`SocialSTGCNN.forward`.

        Args:
            nodes: [N, 2, T_obs, V] observed displacements [m].
            adjacency: [N, T_obs, V, V] normalised graphs.
            mask: bool [N, V] real pedestrians (None: all).

        Returns:
            [N, 5, T_pred, V] raw Gaussian parameters.
        """
        valid = None if mask is None else mask[:, None, None, :].to(nodes.dtype)
        features = F.conv2d(nodes, self.gcn_weight, self.gcn_bias).permute(0, 2, 3, 1)
        h = torch.matmul(adjacency, features).permute(0, 3, 1, 2) + self.gcn_shift
        if valid is not None:
            h = h * valid
        h = torch.prelu(h, self.act_in)
        h = F.conv2d(h, self.temporal_weight, self.temporal_bias, padding=self.temporal_padding)
        residual = F.conv2d(nodes, self.res_weight, self.res_bias)
        x = h + residual
        if valid is not None:
            x = x * valid
        x = self._swap(torch.prelu(x, self.block_act))
        for index, (weight, bias, slope) in enumerate(self.txp):
            y = torch.prelu(F.conv2d(x, weight, bias, padding=1), slope)
            x = y if index == 0 else y + x
            if valid is not None:
                x = x * valid
        x = F.conv2d(x, self.out_weight, self.out_bias, padding=1)
        if valid is not None:
            x = x * valid
        raw = self._swap(x)
        if not self.residual_cv:
            return raw
        return add_constant_velocity(raw, nodes, self.cv_fraction)
