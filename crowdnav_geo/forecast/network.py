"""Social-STGCNN (Mohamed et al., CVPR 2020) as the reference code behaves, batched with padding.

One ST-GCN block (1x1 conv 2->5, per-step graph product, BatchNorm, PReLU, (3x1) temporal conv,
BatchNorm, residual 1x1 conv + BatchNorm, PReLU), then the time-extrapolator TXP-CNN (3x3 conv
8->12 + PReLU, three residual 3x3 convs 12->12 + PReLU, a final 3x3 conv 12->12). Module names
match the reference checkpoint keys (``st_gcns.0.gcn.conv``, ``tpcnns.0``, ``tpcnn_ouput``,
``prelus.0``...); the reference's never-called ``tpcnns[4]`` / ``prelus[4]`` are not built.

Batched inputs are padded along the pedestrian axis; the TXP-CNN's 3x3 kernels slide across that
axis, so every TXP-CNN layer's output is multiplied by the pedestrian mask (and the ST-GCN block's
BatchNorms zero it) to keep padding at exactly 0, which makes a batched forward equal to
per-window forwards.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import torch
from torch import Tensor, nn

from crowdnav_geo.forecast.batchnorm import BatchStats, MaskedBatchNorm2d

Reshape = Literal["view", "permute"]

#: Parameters of the reference model, including its unused ``tpcnns[4]`` / ``prelus[4]``.
REFERENCE_PARAMETER_COUNT = 7563
#: Parameters the forward pass uses.
USED_PARAMETER_COUNT = 6254


@dataclass(frozen=True)
class NetworkConfig:
    """Shape and reference-compatibility options of :class:`SocialSTGCNN`.

    Attributes:
        obs_len: Observed steps (8).
        pred_len: Predicted steps (12).
        in_channels: Node features (2: displacement x, y [m]).
        out_channels: Gaussian parameters per step (5: mu_x, mu_y, raw sigma_x, raw sigma_y,
            raw rho).
        temporal_kernel: Temporal conv size of the ST-GCN block (3).
        num_residual_txp: Residual 3x3 convs of the TXP-CNN (3 in the reference forward).
        reshape: ``view`` reinterprets (N, C, T, V) memory as (N, T, C, V) like the reference
            (checkpoint-compatible); ``permute`` swaps the axes for real.
        batch_stats: BatchNorm statistics in training: ``window`` (the reference's per-window
            statistics) or ``batch``.
        residual_cv: Ours, not the paper's: the predicted step means are a residual added to
            each pedestrian's last observed displacement (constant velocity), so an untrained
            or uninformed network already forecasts constant velocity. False is the paper's
            network exactly.
        cv_fraction: With ``residual_cv``, the fraction of the last observed displacement that
            the residual is added to (1.0: constant velocity; 0.5: half of it, so the network
            supplies the other half from what it learned). Must lie in (0, 1].
    """

    obs_len: int = 8
    pred_len: int = 12
    in_channels: int = 2
    out_channels: int = 5
    temporal_kernel: int = 3
    num_residual_txp: int = 3
    reshape: Reshape = "view"
    batch_stats: BatchStats = "window"
    residual_cv: bool = False
    cv_fraction: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 < self.cv_fraction <= 1.0:
            raise ValueError(f"cv_fraction must lie in (0, 1], got {self.cv_fraction!r}")
        if self.cv_fraction != 1.0 and not self.residual_cv:
            raise ValueError(f"cv_fraction {self.cv_fraction!r} needs residual_cv")
        if self.reshape not in ("view", "permute"):
            raise ValueError(f"reshape must be 'view' or 'permute', got {self.reshape!r}")
        if self.temporal_kernel % 2 != 1:
            raise ValueError(f"temporal_kernel must be odd, got {self.temporal_kernel}")


class GraphConv(nn.Module):
    """1x1 conv on node features, then each step's features multiplied by that step's A_t."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels, kernel_size=1)

    def forward(self, x: Tensor, adjacency: Tensor) -> Tensor:
        """X [N, C_in, T, V], adjacency [N, T, V, V] -> [N, C_out, T, V]; out_i = sum_j A_ij x_j."""
        features = self.conv(x).permute(0, 2, 3, 1)  # [N, T, V, C]
        return torch.matmul(adjacency, features).permute(0, 3, 1, 2)


class STGCNBlock(nn.Module):
    """The spatio-temporal graph convolution block (the reference's ``st_gcn``)."""

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        hidden = config.out_channels
        pad = (config.temporal_kernel - 1) // 2
        self.gcn = GraphConv(config.in_channels, hidden)
        self.tcn = nn.ModuleList(
            [
                MaskedBatchNorm2d(hidden, config.batch_stats),
                nn.PReLU(),
                nn.Conv2d(hidden, hidden, (config.temporal_kernel, 1), padding=(pad, 0)),
                MaskedBatchNorm2d(hidden, config.batch_stats),
            ]
        )
        self.residual = nn.ModuleList(
            [
                nn.Conv2d(config.in_channels, hidden, 1),
                MaskedBatchNorm2d(hidden, config.batch_stats),
            ]
        )
        self.prelu = nn.PReLU()

    def forward(self, x: Tensor, adjacency: Tensor, valid: Tensor) -> Tensor:
        """X [N, 2, T, V] -> [N, 5, T, V]; ``valid`` float [N, 1, 1, V]."""
        norm_in, act, temporal, norm_out = self.tcn
        res_conv, res_norm = self.residual
        # Masked BatchNorm ignores and zeroes padding, A has zero rows for padding and
        # PReLU(0) = 0, so nothing else in the block needs an explicit mask.
        residual = res_norm(res_conv(x), valid)
        h = act(norm_in(self.gcn(x, adjacency), valid))
        h = norm_out(temporal(h), valid)
        return self.prelu(h + residual)


class SocialSTGCNN(nn.Module):
    """Social-STGCNN: ST-GCN block + TXP-CNN, batched over padded windows.

    Args:
        config: Network options.
        generator: Seeded generator for the initial weights (PyTorch's default init scheme).
    """

    def __init__(
        self, config: NetworkConfig | None = None, generator: torch.Generator | None = None
    ):
        super().__init__()
        self.config = config or NetworkConfig()
        c = self.config
        self.st_gcns = nn.ModuleList([STGCNBlock(c)])
        self.tpcnns = nn.ModuleList(
            [nn.Conv2d(c.obs_len, c.pred_len, 3, padding=1)]
            + [nn.Conv2d(c.pred_len, c.pred_len, 3, padding=1) for _ in range(c.num_residual_txp)]
        )
        self.tpcnn_ouput = nn.Conv2d(c.pred_len, c.pred_len, 3, padding=1)
        self.prelus = nn.ModuleList([nn.PReLU() for _ in range(c.num_residual_txp + 1)])
        reset_parameters(self, generator)

    def _swap(self, x: Tensor) -> Tensor:
        n, a, b, v = x.shape
        if self.config.reshape == "view":
            return x.reshape(n, b, a, v)  # the reference's .view: reinterprets memory
        return x.permute(0, 2, 1, 3).contiguous()

    def forward(self, nodes: Tensor, adjacency: Tensor, mask: Tensor | None = None) -> Tensor:
        """Predict per-step Gaussian parameters.

        Args:
            nodes: [N, 2, T_obs, V] observed displacements [m] (step 0 is 0).
            adjacency: [N, T_obs, V, V] normalised graphs.
            mask: bool [N, V] real pedestrians (None: all).

        Returns:
            [N, 5, T_pred, V]: mu_x, mu_y [m], raw log sigma_x, raw log sigma_y, raw atanh rho.
        """
        if mask is None:
            valid = torch.ones_like(nodes[:, :1, :1, :])
        else:
            valid = mask[:, None, None, :].to(nodes.dtype)
        x = self.st_gcns[0](nodes, adjacency, valid)
        x = self._swap(x)
        x = self.prelus[0](self.tpcnns[0](x)) * valid
        for conv, act in zip(self.tpcnns[1:], self.prelus[1:], strict=True):
            x = (act(conv(x)) + x) * valid
        x = self.tpcnn_ouput(x) * valid
        raw = self._swap(x)
        if not self.config.residual_cv:
            return raw
        return add_constant_velocity(raw, nodes, self.config.cv_fraction)


def add_constant_velocity(raw: Tensor, nodes: Tensor, fraction: float = 1.0) -> Tensor:
    """Add (a fraction of) each pedestrian's last observed displacement to the step means.

    Args:
        raw: [N, 5, T_pred, V] network output (mu_x, mu_y first).
        nodes: [N, 2, T_obs, V] observed displacements [m]; padding is zero, so it stays zero.
        fraction: Share of the last displacement added (1.0: all of it).

    Returns:
        [N, 5, T_pred, V] with ``mu += fraction * nodes[:, :, -1]`` at every predicted step.
    """
    last = nodes[:, :, -1:, :]
    if fraction != 1.0:  # (x 1.0 is exact, but one more op on every in-loop forecast)
        last = fraction * last
    return torch.cat([raw[:, :2] + last, raw[:, 2:]], dim=1)


@torch.no_grad()
def reset_parameters(model: nn.Module, generator: torch.Generator | None) -> None:
    """PyTorch's default initialisation (kaiming-uniform convs, PReLU 0.25, BN 1/0), seeded."""
    for module in model.modules():
        if isinstance(module, nn.Conv2d):
            nn.init.kaiming_uniform_(module.weight, a=math.sqrt(5), generator=generator)
            if module.bias is not None:
                fan_in = module.weight[0].numel()
                bound = 1.0 / math.sqrt(fan_in)
                nn.init.uniform_(module.bias, -bound, bound, generator=generator)
        elif isinstance(module, nn.PReLU):
            module.weight.fill_(0.25)
        elif isinstance(module, nn.BatchNorm2d):
            module.reset_parameters()


def count_parameters(model: nn.Module) -> int:
    """Trainable parameters of ``model``."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def reference_parameter_count(model: SocialSTGCNN) -> int:
    """Parameters the reference model reports: ours plus its unused ``tpcnns[4]``/``prelus[4]``."""
    unused_conv = model.tpcnns[-1]
    assert isinstance(unused_conv, nn.Conv2d)
    extra = sum(p.numel() for p in unused_conv.parameters()) + 1  # + one PReLU weight
    return count_parameters(model) + extra
