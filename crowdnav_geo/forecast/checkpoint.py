"""Loading and saving forecaster weights; importing Social-STGCNN reference checkpoints.

Our weight file is ``torch.save`` of a plain dict (format tag, network and graph configs, state
dict), read back with ``torch.load(weights_only=True)``. A reference ``val_best.pth`` (a bare
state dict) is recognised by its keys; its unused ``tpcnns.4`` / ``prelus.4`` are dropped.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from crowdnav_geo.config import apply_overrides, config_to_dict
from crowdnav_geo.errors import CheckpointError, ConfigError
from crowdnav_geo.forecast.graphs import GraphConfig
from crowdnav_geo.forecast.network import NetworkConfig, SocialSTGCNN
from crowdnav_geo.io import atomic_path

FORMAT = "crowdnav-geo/social-stgcnn"
FORMAT_VERSION = 1
#: Reference parameters the reference forward never calls.
UNUSED_REFERENCE_PREFIXES = ("tpcnns.4.", "prelus.4.")


def expected_shapes(network: NetworkConfig | None = None) -> dict[str, tuple[int, ...]]:
    """Key -> shape of our state dict (buffers included)."""
    model = SocialSTGCNN(network)
    return {key: tuple(value.shape) for key, value in model.state_dict().items()}


def import_reference_state_dict(
    state_dict: dict[str, Any], source: str = "state dict"
) -> dict[str, torch.Tensor]:
    """Convert a Social-STGCNN reference state dict to ours.

    Args:
        state_dict: Keys ``st_gcns.0.gcn.conv.*``, ``st_gcns.0.tcn.{0,1,2,3}.*``,
            ``st_gcns.0.residual.{0,1}.*``, ``st_gcns.0.prelu.*``, ``tpcnns.{0..4}.*``,
            ``tpcnn_ouput.*``, ``prelus.{0..4}.*``.
        source: Name used in error messages (e.g. the file path).

    Returns:
        A state dict for :class:`SocialSTGCNN` with the default :class:`NetworkConfig`.

    Raises:
        CheckpointError: missing or unexpected keys, or a tensor of the wrong shape.
    """
    kept = {
        key.removeprefix("module."): value
        for key, value in state_dict.items()
        if not key.removeprefix("module.").startswith(UNUSED_REFERENCE_PREFIXES)
    }
    check_state_dict(kept, NetworkConfig(), source)
    return kept


def check_state_dict(state_dict: dict[str, Any], network: NetworkConfig, source: str) -> None:
    """Raise :class:`CheckpointError` unless ``state_dict`` fits :class:`SocialSTGCNN`."""
    shapes = expected_shapes(network)
    missing = sorted(set(shapes) - set(state_dict))
    unexpected = sorted(set(state_dict) - set(shapes))
    if missing or unexpected:
        raise CheckpointError(
            f"{source}: not a Social-STGCNN checkpoint of this architecture; missing keys "
            f"{missing[:6]}{'...' if len(missing) > 6 else ''}, unexpected keys "
            f"{unexpected[:6]}{'...' if len(unexpected) > 6 else ''}"
        )
    for key, shape in shapes.items():
        value = state_dict[key]
        if not isinstance(value, torch.Tensor):
            raise CheckpointError(f"{source}: {key} is a {type(value).__name__}, not a tensor")
        if tuple(value.shape) != shape:
            raise CheckpointError(
                f"{source}: {key} has shape {tuple(value.shape)}, expected {shape}"
            )
        if value.is_floating_point() and not torch.isfinite(value).all():
            raise CheckpointError(f"{source}: {key} holds NaN or inf")


def _configs(payload: dict[str, Any], source: str) -> tuple[NetworkConfig, GraphConfig]:
    try:
        network = apply_overrides(NetworkConfig(), payload.get("network", {}), where="network")
        graph = apply_overrides(GraphConfig(), payload.get("graph", {}), where="graph")
    except (ConfigError, ValueError) as error:
        raise CheckpointError(f"{source}: bad config in checkpoint: {error}") from error
    return network, graph


def read_weights(path: str | os.PathLike[str]) -> tuple[SocialSTGCNN, GraphConfig]:
    """Load a weight file (ours or a reference ``.pth``) into an eval-mode model.

    Args:
        path: A file written by :func:`write_weights`, or a reference state dict.

    Returns:
        ``(model, graph_config)``; a reference checkpoint gets the reference graph
        (complete + inverse on displacements).

    Raises:
        CheckpointError: unreadable/corrupt file, another architecture, wrong shapes.
    """
    source = str(path)
    if not Path(path).is_file():
        raise CheckpointError(f"{source}: no such checkpoint file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises many types for corrupt files
        raise CheckpointError(f"{source}: cannot read checkpoint ({error})") from error
    if not isinstance(payload, dict):
        raise CheckpointError(f"{source}: expected a dict, found {type(payload).__name__}")
    if payload.get("format") == FORMAT:
        if payload.get("version") != FORMAT_VERSION:
            raise CheckpointError(
                f"{source}: format version {payload.get('version')!r}, this library reads "
                f"{FORMAT_VERSION}"
            )
        network, graph = _configs(payload, source)
        state_dict = payload.get("state_dict")
        if not isinstance(state_dict, dict):
            raise CheckpointError(f"{source}: missing 'state_dict'")
        check_state_dict(state_dict, network, source)
    elif "format" in payload:
        raise CheckpointError(f"{source}: unknown checkpoint format {payload['format']!r}")
    else:
        network, graph = NetworkConfig(), GraphConfig()
        state_dict = import_reference_state_dict(payload, source)
    model = SocialSTGCNN(network)
    model.load_state_dict(state_dict)
    model.eval()
    return model, graph


def weights_payload(model: SocialSTGCNN, graph: GraphConfig) -> dict[str, Any]:
    """The dict :func:`write_weights` saves."""
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "network": config_to_dict(model.config),
        "graph": config_to_dict(graph),
        "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
    }


def write_weights(path: str | os.PathLike[str], model: SocialSTGCNN, graph: GraphConfig) -> None:
    """Save ``model`` and its graph config atomically to ``path``."""
    with atomic_path(path) as tmp:
        torch.save(weights_payload(model, graph), tmp)
