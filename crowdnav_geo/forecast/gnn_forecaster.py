"""The geometric GNN forecasters: the paper's Social-STGCNN and the loop variant.

- ``gnn_paper``: the paper's network exactly (the forecaster table's network), with the ETH/UCY
  deploy weights (``crowdnav_geo/resources/forecast/deploy/``, trained on all eight recordings).
- ``gnn_loop``: the same network predicting the residual from constant velocity, trained with the
  NLL plus a mean-forecast ADE term, so that its mean forecast (what a planner uses) is at least
  as good as constant velocity. Weight sets: ``eth_ucy`` (real people), ``social_force`` and
  ``orca`` (the simulator's own crowds).
- ``gnn``: the default, the variant that measures best online (``gnn_loop``).

The model is kept in eval mode and called under ``torch.inference_mode``.
"""

from __future__ import annotations

import json
import operator
import os
import warnings
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from crowdnav_geo.data.recordings import FRAME_PERIOD_S  # every shipped set's frame period
from crowdnav_geo.errors import CheckpointError
from crowdnav_geo.forecast.base import (
    Forecast,
    Forecaster,
    forecast_from_gaussians,
    register_forecaster,
)
from crowdnav_geo.forecast.checkpoint import read_weights
from crowdnav_geo.forecast.fused import FusedSTGCNN
from crowdnav_geo.forecast.graphs import GraphConfig, build_graphs, step_displacements
from crowdnav_geo.forecast.graphs_numpy import complete_inverse_graphs, numpy_graph_supported
from crowdnav_geo.forecast.network import SocialSTGCNN
from crowdnav_geo.forecast.network_numba import CompiledSTGCNN, compiled_network

DEPLOY_PACKAGE = "crowdnav_geo"
DEPLOY_PARTS = ("resources", "forecast", "deploy", "weights.pt")
#: Shipped weight sets of the loop variant: name -> folder under resources/forecast/.
LOOP_WEIGHT_SETS = {
    "eth_ucy": "loop_eth_ucy",
    "social_force": "loop_social_force",
    "orca": "loop_orca",
}


def deploy_weights_path() -> Path:
    """Path of the shipped paper-network deploy weights inside the installed package."""
    resource = resources.files(DEPLOY_PACKAGE).joinpath(*DEPLOY_PARTS)
    return Path(str(resource))


def loop_weights_path(weight_set: str) -> Path:
    """Path of a shipped loop-variant weight set (``eth_ucy``, ``social_force``, ``orca``).

    Raises:
        CheckpointError: an unknown set name, or a set that is not shipped.
    """
    if weight_set not in LOOP_WEIGHT_SETS:
        raise CheckpointError(
            f"unknown weight set {weight_set!r}; shipped sets: {', '.join(LOOP_WEIGHT_SETS)}"
        )
    parts = ("resources", "forecast", LOOP_WEIGHT_SETS[weight_set], "weights.pt")
    return Path(str(resources.files(DEPLOY_PACKAGE).joinpath(*parts)))


def weights_card(checkpoint: Path) -> dict[str, Any] | None:
    """The ``card.json`` beside a weight file, or None if there is none (or it is unreadable)."""
    path = checkpoint.with_name("card.json")
    try:
        card = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return card if isinstance(card, dict) else None


def check_weights_fit(
    checkpoint: Path, behavior: str | None, frame_period: float = FRAME_PERIOD_S
) -> None:
    """Check that a weight file was trained for this crowd and this frame period.

    Args:
        checkpoint: The weight file (its card, if any, sits beside it).
        behavior: The crowd it will forecast: ``eth_ucy`` (replayed people), ``social_force``,
            ``orca``, or None to skip the behaviour check.
        frame_period: The frame period of the histories it will see [s].

    Raises:
        CheckpointError: the card states another frame period.

    Warns:
        UserWarning: the card states another crowd behaviour (both are named).
    """
    card = weights_card(checkpoint)
    if card is None:
        return
    trained_period = card.get("frame_period", FRAME_PERIOD_S)
    if abs(float(trained_period) - frame_period) > 1e-9:
        raise CheckpointError(
            f"{checkpoint}: trained on frames {trained_period} s apart, but this environment's "
            f"forecaster frames are {frame_period} s apart"
        )
    trained_behavior = card.get("behavior", "eth_ucy")
    if behavior is not None and trained_behavior != behavior:
        warnings.warn(
            f"{checkpoint}: trained on {trained_behavior!r} crowds, used on {behavior!r} crowds",
            UserWarning,
            stacklevel=3,
        )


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
    adjacency = build_graphs(history, mask, graph)
    nodes = steps.permute(0, 3, 1, 2)
    return gaussian_parameters(model(nodes, adjacency, mask))


def gaussian_parameters(raw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Network output [B, 5, 12, N] -> ``(mu [B, 12, N, 2] m, sigma [B, 12, N, 2] m, rho)``."""
    raw = raw.permute(0, 2, 3, 1)
    return raw[..., 0:2], torch.exp(raw[..., 2:4]), torch.tanh(raw[..., 4])


_VERSION = operator.attrgetter("_version")  # a tensor's in-place modification counter


class _FusedCache:
    """Inference copies of ``model`` and the in-place versions of the tensors they came from.

    Attributes:
        fused: The BatchNorm-folded torch copy.
        compiled: The same as one compiled call, or None without numba.
    """

    def __init__(self, model: SocialSTGCNN) -> None:
        self.model = model
        self.tensors = [*model.parameters(), *model.buffers()]
        self.version = self._version()
        self.fused = FusedSTGCNN(model)
        self.compiled = compiled_network(self.fused)

    def _version(self) -> int:
        return sum(map(_VERSION, self.tensors))

    def stale(self) -> bool:
        """True once any weight or running statistic was modified in place (e.g. training)."""
        return self._version() != self.version


@register_forecaster("gnn_paper")
class GNNForecaster(Forecaster):
    """Social-STGCNN with a geometric graph; probabilistic (bivariate Gaussian per step).

    Args:
        checkpoint: A weight file (ours or a Social-STGCNN reference ``.pth``); default: the
            shipped deploy weights of the paper's network.
    """

    probabilistic = True
    #: Build the default graph with :mod:`~crowdnav_geo.forecast.graphs_numpy` (the same float64
    #: arithmetic as ``build_graphs``, faster for small scenes); False always uses ``build_graphs``.
    numpy_graphs: ClassVar[bool] = True
    #: Run the network as one compiled call (:mod:`~crowdnav_geo.forecast.network_numba`) when
    #: numba is installed; False always runs the torch copy. The two agree to float32 rounding.
    compiled_network: ClassVar[bool] = True
    #: Above this many pedestrian slots in one call (scenes x pedestrians) the torch network
    #: runs instead: its per-call dispatch is then amortised and its convolutions are faster
    #: (measured crossover on the project's 2-core CPU: 500-640 slots, from 16 x 40 to 64 x 10).
    compiled_max_slots: ClassVar[int] = 480

    def __init__(self, checkpoint: str | os.PathLike[str] | None = None) -> None:
        self.checkpoint = Path(checkpoint) if checkpoint is not None else self.default_weights()
        self.model, self.graph = read_weights(self.checkpoint)
        self.model.requires_grad_(False)
        self._fused: _FusedCache | None = None

    @classmethod
    def default_weights(cls) -> Path:
        """The weight file used when no checkpoint is given."""
        return deploy_weights_path()

    @classmethod
    def from_model(cls, model: SocialSTGCNN, graph: GraphConfig) -> GNNForecaster:
        """Wrap an in-memory model (e.g. straight after training)."""
        forecaster = cls.__new__(cls)
        forecaster.checkpoint = Path("<in memory>")
        forecaster.model, forecaster.graph = model, graph
        forecaster._fused = None
        return forecaster

    def _inference_copies(self) -> _FusedCache:
        cache = self._fused
        if cache is None or cache.model is not self.model or cache.stale():
            self._fused = cache = _FusedCache(self.model)
        return cache

    def fused_model(self) -> FusedSTGCNN:
        """The BatchNorm-folded inference copy, rebuilt if the weights changed since."""
        return self._inference_copies().fused

    def compiled_model(self) -> CompiledSTGCNN | None:
        """The compiled inference copy (None without numba), rebuilt if the weights changed."""
        return self._inference_copies().compiled

    def uses_compiled_network(self, slots: int) -> bool:
        """Whether a call with ``slots`` scenes x pedestrians runs the compiled network."""
        return self._network_for(slots) is not None

    def _network_for(self, slots: int) -> CompiledSTGCNN | None:
        """The compiled copy if a call of ``slots`` scenes x pedestrians runs it, else None."""
        if not self.compiled_network or slots > self.compiled_max_slots:
            return None
        return self._inference_copies().compiled

    def _predict_batch(self, history: np.ndarray, mask: np.ndarray) -> Forecast:
        if self.model.training:  # checked, not reset every call: .eval() walks all modules
            self.model.eval()
        everyone = bool(mask.all())  # the env's common case: the network skips its masking
        compiled = self._network_for(mask.size)
        if self.numpy_graphs and numpy_graph_supported(self.graph):
            steps = np.zeros_like(history)
            np.subtract(history[:, 1:], history[:, :-1], out=steps[:, 1:])
            adjacency = complete_inverse_graphs(
                history, None if everyone else mask, self.graph.kernel_on
            )
            if compiled is not None:  # numpy in, numpy out: no torch call at all
                mu, sigma, rho = compiled(steps, adjacency, mask)
                return forecast_from_gaussians(mu, sigma, rho, history[:, -1], mask)
            nodes, graphs = torch.from_numpy(steps), torch.from_numpy(adjacency)
        else:
            with torch.inference_mode():
                positions = torch.from_numpy(history)
                nodes = step_displacements(positions)
                graphs = build_graphs(positions, torch.from_numpy(mask), self.graph)
            if compiled is not None:
                mu, sigma, rho = compiled(nodes.numpy(), graphs.numpy(), mask)
                return forecast_from_gaussians(mu, sigma, rho, history[:, -1], mask)
        with torch.inference_mode():
            valid = None if everyone else torch.from_numpy(mask)
            raw = self.fused_model()(nodes.permute(0, 3, 1, 2), graphs, valid)
            mean, std, corr = gaussian_parameters(raw)
        return forecast_from_gaussians(
            mean.numpy(), std.numpy(), corr.numpy(), history[:, -1], mask
        )


@register_forecaster("gnn_loop")
class LoopGNNForecaster(GNNForecaster):
    """The loop variant: residual from constant velocity, NLL + mean-ADE training.

    Args:
        checkpoint: A weight file; default: the shipped weight set ``weights``.
        weights: A shipped set: ``eth_ucy`` (default), ``social_force`` or ``orca``.
    """

    default_set: ClassVar[str] = "eth_ucy"

    def __init__(
        self, checkpoint: str | os.PathLike[str] | None = None, weights: str | None = None
    ) -> None:
        if checkpoint is None:
            checkpoint = loop_weights_path(weights or self.default_set)
        super().__init__(checkpoint)

    @classmethod
    def default_weights(cls) -> Path:
        """The ``eth_ucy`` loop weights."""
        return loop_weights_path(cls.default_set)


@register_forecaster("gnn")
class DefaultGNNForecaster(LoopGNNForecaster):
    """The default GNN forecaster: the loop variant, which measures best online."""
