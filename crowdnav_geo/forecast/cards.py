"""JSON cards beside forecaster weights: what was trained, on what, how, and how well."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from crowdnav_geo._version import __version__
from crowdnav_geo.config import config_to_dict
from crowdnav_geo.data.recordings import FRAME_PERIOD_S
from crowdnav_geo.data.simulated import SimSource, is_sim_source
from crowdnav_geo.forecast.network import count_parameters, reference_parameter_count
from crowdnav_geo.forecast.train import TrainConfig, TrainResult
from crowdnav_geo.io import atomic_write_json

CARD_FILE = "card.json"
CARD_SCHEMA = 1


def library_versions() -> dict[str, str]:
    """Versions of the libraries that shape the results."""
    return {
        "crowdnav_geo": __version__,
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
    }


def training_source(scene: str) -> str:
    """The card's ``source``: ``eth_ucy:<split>`` or the simulated source text."""
    return scene if is_sim_source(scene) else f"eth_ucy:{scene}"


def crowd_behavior(scene: str) -> str:
    """The crowd a run learned from: ``eth_ucy`` (real people) or a simulated behaviour."""
    return SimSource.parse(scene).behavior if is_sim_source(scene) else "eth_ucy"


def training_card(
    config: TrainConfig,
    result: TrainResult,
    train_data: str,
    val_data: str,
    command: str,
    metrics: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A card describing a training run.

    Args:
        config: The training config.
        result: What :func:`~crowdnav_geo.forecast.train.train` returned.
        train_data: Human-readable description of the training windows.
        val_data: Same for validation.
        command: The command line that produced the run.
        metrics: Test metrics (``{"test": evaluate(...)}``) if evaluated.
    """
    return {
        "schema": CARD_SCHEMA,
        "kind": "forecaster",
        "forecaster": "gnn_loop" if config.network.residual_cv else "gnn_paper",
        "source": training_source(config.scene),
        "behavior": crowd_behavior(config.scene),
        "frame_period": FRAME_PERIOD_S,
        "weights": "weights.pt",
        "config": config_to_dict(config),
        "seed": config.seed,
        "command": command,
        "trained_on": train_data,
        "validated_on": val_data,
        "epochs_run": len(result.history),
        "best_epoch": result.best_epoch,
        "best_val_loss": result.best_val_loss,
        "train_seconds": round(sum(h["seconds"] for h in result.history), 2),
        "parameters": count_parameters(result.model),
        "reference_parameters": reference_parameter_count(result.model),
        "metrics": metrics or {},
        "versions": library_versions(),
    }


def write_card(folder: str | os.PathLike[str], card: dict[str, Any]) -> Path:
    """Write ``card`` atomically as ``folder/card.json``."""
    path = Path(folder) / CARD_FILE
    atomic_write_json(path, card)
    return path
