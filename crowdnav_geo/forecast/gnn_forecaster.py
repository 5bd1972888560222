"""The geometric GNN forecaster the environment uses by default (Social-STGCNN weights).

Without arguments it loads the deploy checkpoint shipped as package data
(``crowdnav_geo/resources/forecast/deploy/weights.pt``, trained on all eight ETH/UCY recordings;
see the card beside it). The model is kept in eval mode and called under ``torch.inference_mode``.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

import numpy as np
import torch

from crowdnav_geo.forecast.base import (
    Forecast,
    Forecaster,
    forecast_from_steps,
    register_forecaster,
)
from crowdnav_geo.forecast.checkpoint import read_weights
from crowdnav_geo.forecast.fused import FusedSTGCNN
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs, step_displacements
from crowdnav_geo.forecast.network import SocialSTGCNN

DEPLOY_PACKAGE = "crowdnav_geo"
DEPLOY_PARTS = ("resources", "forecast", "deploy", "weights.pt")


def deploy_weights_path() -> Path:
    """Path of the shipped deploy weights inside the installed package."""
    resource = resources.files(DEPLOY_PACKAGE).joinpath(*DEPLOY_PARTS)
    return Path(str(resource))


def predict_steps(
    model: SocialSTGCNN | FusedSTGCNN,
    graph: GraphConfig,
    history: torch.Tensor,
    mask: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-step Gaussians of the future displacements.

    Args:
        model: An eval-mode network, or its fused inference copy.
        graph: The graph it was trained with.
        history: float32 [B, 8, N, 2] absolute positions [m]; masked-out slots zero.
        mask: bool [B, N].

    Returns:
        ``(mu [B, 12, N, 2] m, sigma [B, 12, N, 2] m, rho [B, 12, N])``.
    """
    steps = step_displacements(history)
    adjacency = build_graphs(history, mask, graph, steps)
    nodes = steps.permute(0, 3, 1, 2)
    raw = model(nodes, adjacency, mask).permute(0, 2, 3, 1)
    return raw[..., 0:2], torch.exp(raw[..., 2:4]), torch.tanh(raw[..., 4])


class _FusedCache:
    """A fused copy of ``model`` and the in-place versions of the tensors it was built from."""

    def __init__(self, model: SocialSTGCNN) -> None:
        self.model = model
        self.tensors = [*model.parameters(), *model.buffers()]
        self.version = self._version()
        self.fused = FusedSTGCNN(model)

    def _version(self) -> int:
        return sum(t._version for t in self.tensors)

    def stale(self) -> bool:
        """True once any weight or running statistic was modified in place (e.g. training)."""
        return self._version() != self.version


@register_forecaster("gnn")
class GNNForecaster(Forecaster):
    """Social-STGCNN with a geometric graph; probabilistic (bivariate Gaussian per step).

    Args:
        checkpoint: A weight file (ours or a Social-STGCNN reference ``.pth``); default: the
            shipped deploy weights.
    """

    probabilistic = True

    def __init__(self, checkpoint: str | os.PathLike[str] | None = None) -> None:
        self.checkpoint = Path(checkpoint) if checkpoint is not None else deploy_weights_path()
        self.model, self.graph = read_weights(self.checkpoint)
        self.model.requires_grad_(False)
        self._fused: _FusedCache | None = None

    @classmethod
    def from_model(cls, model: SocialSTGCNN, graph: GraphConfig) -> GNNForecaster:
        """Wrap an in-memory model (e.g. straight after training)."""
        forecaster = cls.__new__(cls)
        forecaster.checkpoint = Path("<in memory>")
        forecaster.model, forecaster.graph = model, graph
        forecaster._fused = None
        return forecaster

    def fused_model(self) -> FusedSTGCNN:
        """The BatchNorm-folded inference copy, rebuilt if the weights changed since."""
        cache = self._fused
        if cache is None or cache.model is not self.model or cache.stale():
            self._fused = cache = _FusedCache(self.model)
        return cache.fused

    def _predict_batch(self, history: np.ndarray, mask: np.ndarray) -> Forecast:
        if self.model.training:  # checked, not reset every call: .eval() walks all modules
            self.model.eval()
        with torch.inference_mode():
            mu, sigma, rho = predict_steps(
                self.fused_model(), self.graph, torch.from_numpy(history), torch.from_numpy(mask)
            )
        mu_np, sigma_np, rho_np = mu.numpy(), sigma.numpy(), rho.numpy()
        cross = rho_np * sigma_np[..., 0] * sigma_np[..., 1]
        step_cov = np.empty((*mu_np.shape, 2), dtype=np.float32)
        step_cov[..., 0, 0] = sigma_np[..., 0] ** 2
        step_cov[..., 1, 1] = sigma_np[..., 1] ** 2
        step_cov[..., 0, 1] = cross
        step_cov[..., 1, 0] = cross
        return forecast_from_steps(mu_np, step_cov, history[:, -1], mask)
