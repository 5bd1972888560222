"""Training Social-STGCNN with a geometric graph: batched, resumable, deterministic.

The reference feeds one window at a time and averages 128 windows' losses per SGD step; here a
padded batch of 128 windows gives the same loss and gradients in one call (masked loss, masked
per-window BatchNorm). SGD (no momentum) lr 0.01, x0.2 after 150 epochs, 250 epochs; the weights
with the best validation loss are kept. After every epoch the full state (model, optimiser, RNG,
best weights, history) is written atomically to ``last.pt``, and a run restarted with the same
output folder resumes from it.
"""

from __future__ import annotations

import copy
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from crowdnav_geo.config import config_to_dict
from crowdnav_geo.data import WindowSet
from crowdnav_geo.errors import CheckpointError, ConfigError, TrainingError
from crowdnav_geo.forecast.batches import (
    Augmentation,
    Batching,
    WindowTensors,
    batch_indices,
    chunks,
    make_batch,
)
from crowdnav_geo.forecast.checkpoint import write_weights
from crowdnav_geo.forecast.graphs import GraphConfig
from crowdnav_geo.forecast.loss import window_objective
from crowdnav_geo.forecast.network import NetworkConfig, SocialSTGCNN
from crowdnav_geo.io import atomic_path

STATE_FILE = "last.pt"
WEIGHTS_FILE = "weights.pt"


@dataclass(frozen=True)
class TrainConfig:
    """Training options (defaults = the paper / reference).

    Attributes:
        scene: Held-out test scene (``eth``, ``hotel``, ``univ``, ``zara1``, ``zara2``), or
            ``all`` for the deploy checkpoint (train/ and val/ files of all 8 recordings).
        epochs: Passes over the training windows.
        batch_size: Windows per SGD step.
        lr: Initial learning rate.
        lr_step_epochs: Epoch after which the learning rate is multiplied by ``lr_gamma``.
        lr_gamma: Learning-rate factor.
        momentum: SGD momentum (the reference uses none).
        clip_grad: Max gradient norm, or None (the reference default).
        seed: Seeds the weight init (torch.Generator) and the window order (numpy Generator).
        batching: ``bucket`` (windows sorted by pedestrian count into batches, less padding),
            ``random`` (the reference's uniform shuffle, each batch padded to its widest window)
            or ``random_chunked`` (the same batches, computed in chunks of similar pedestrian
            counts; exact with per-window BatchNorm, much less padding).
        rotation_augment: Rotate every training window by a random angle (ours, not the paper's).
        flip_augment: Mirror half of the training windows, y -> -y (ours).
        scale_augment: Scale every training window by a factor uniform in
            [1 - scale_augment, 1 + scale_augment]; 0 is off (ours).
        mean_ade_weight: Weight of the mean-forecast ADE term added to the NLL [nats per m]
            (ours; 0 is the paper's loss). Validation uses the same objective.
        num_threads: ``torch.set_num_threads`` during training.
        graph: Which graph and kernel.
        network: Network options.
    """

    scene: str = "eth"
    epochs: int = 250
    batch_size: int = 128
    lr: float = 0.01
    lr_step_epochs: int = 150
    lr_gamma: float = 0.2
    momentum: float = 0.0
    clip_grad: float | None = None
    seed: int = 0
    batching: Literal["bucket", "random", "random_chunked"] = "bucket"
    rotation_augment: bool = False
    flip_augment: bool = False
    scale_augment: float = 0.0
    mean_ade_weight: float = 0.0
    num_threads: int = 1
    graph: GraphConfig = field(default_factory=GraphConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self) -> None:
        for key in ("epochs", "batch_size", "num_threads"):
            if getattr(self, key) < 1:
                raise ConfigError(f"train.{key} must be >= 1, got {getattr(self, key)}")
        if not self.lr > 0:
            raise ConfigError(f"train.lr must be > 0, got {self.lr}")
        if not 0.0 <= self.scale_augment < 1.0:
            raise ConfigError(f"train.scale_augment must be in [0, 1), got {self.scale_augment}")
        if self.batching == "random_chunked" and self.network.batch_stats != "window":
            raise ConfigError(
                "train.batching = 'random_chunked' is exact only with per-window BatchNorm "
                f"statistics (network.batch_stats = 'window'), got {self.network.batch_stats!r}"
            )
        if not (self.mean_ade_weight >= 0 and self.mean_ade_weight < float("inf")):
            raise ConfigError(
                f"train.mean_ade_weight must be finite and >= 0, got {self.mean_ade_weight}"
            )


@dataclass
class TrainResult:
    """What :func:`train` returns.

    Attributes:
        model: The best-validation model, eval mode.
        best_val_loss: Its validation NLL.
        best_epoch: The epoch (0-based) it came from.
        history: Per-epoch ``{"epoch", "train_loss", "val_loss", "lr", "seconds"}``.
        seconds: Wall time of the epochs run in this call [s].
        resumed_from: Epoch the run resumed at (0 for a fresh run).
    """

    model: SocialSTGCNN
    best_val_loss: float
    best_epoch: int
    history: list[dict[str, float]]
    seconds: float
    resumed_from: int


def learning_rate(config: TrainConfig, epoch: int) -> float:
    """The learning rate of ``epoch`` (0-based): x``lr_gamma`` once ``lr_step_epochs`` are done."""
    return config.lr * (config.lr_gamma if epoch >= config.lr_step_epochs else 1.0)


def validation_loss(
    model: SocialSTGCNN, data: WindowTensors, batch_size: int, mean_ade_weight: float = 0.0
) -> float:
    """Mean per-window objective of ``data`` in eval mode (the NLL when the weight is 0)."""
    model.eval()
    total, count = 0.0, 0
    with torch.inference_mode():
        for indices in batch_indices(data.num_peds, batch_size, None, "bucket"):
            batch = make_batch(data, indices)
            raw = model(batch.nodes, batch.graphs, batch.mask)
            losses = window_objective(raw, batch.target, batch.mask, mean_ade_weight)
            total += float(losses.sum())
            count += len(indices)
    return total / max(count, 1)


def _train_epoch(
    model: SocialSTGCNN,
    optimizer: torch.optim.Optimizer,
    data: WindowTensors,
    config: TrainConfig,
    rng: np.random.Generator,
) -> float:
    model.train()
    batching: Batching = config.batching
    augmentation = Augmentation(config.rotation_augment, config.flip_augment, config.scale_augment)
    losses = []
    for indices in batch_indices(data.num_peds, config.batch_size, rng, batching):
        draws = augmentation.draw(rng, len(indices))
        parts = chunks(indices, data.num_peds) if batching == "random_chunked" else [indices]
        optimizer.zero_grad(set_to_none=True)
        total = 0.0
        start = 0
        for part in parts:  # one part unless chunked
            rows = slice(start, start + len(part))
            start += len(part)
            batch = make_batch(data, part, *(d if d is None else d[rows] for d in draws))
            raw = model(batch.nodes, batch.graphs, batch.mask)
            objective = window_objective(raw, batch.target, batch.mask, config.mean_ade_weight)
            # the batch mean, as its parts' shares (a single part: exactly the mean)
            loss = objective.mean() if len(parts) == 1 else objective.sum() / len(indices)
            loss.backward()
            total += float(loss.detach())
        if config.clip_grad is not None:
            torch.nn.utils.clip_grad_norm_(model.parameters(), config.clip_grad)
        optimizer.step()
        losses.append(total)
    return float(np.mean(losses))


def _save_state(path: Path, state: dict[str, Any]) -> None:
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


#: Config keys that may change between a run and its resumption.
RESUME_MAY_CHANGE = ("epochs", "num_threads")


def _resumable_part(config: Any) -> Any:
    if not isinstance(config, dict):
        return config
    return {k: v for k, v in config.items() if k not in RESUME_MAY_CHANGE}


def _load_state(path: Path, config: TrainConfig) -> dict[str, Any]:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:
        raise CheckpointError(
            f"{path}: cannot resume from this training state ({error})"
        ) from error
    if _resumable_part(state.get("config")) != _resumable_part(config_to_dict(config)):
        raise CheckpointError(
            f"{path}: the training state was written with a different config (only "
            f"{', '.join(RESUME_MAY_CHANGE)} may change); remove the folder or use the same "
            "config to resume"
        )
    return dict(state)


def train(
    config: TrainConfig,
    train_windows: WindowSet,
    val_windows: WindowSet,
    out_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    tensorboard_dir: str | os.PathLike[str] | None = None,
    stop_after_epochs: int | None = None,
) -> TrainResult:
    """Train a forecaster; resume from ``out_dir/last.pt`` if present.

    Args:
        config: Training options.
        train_windows: Training windows.
        val_windows: Validation windows (chooses the kept weights).
        out_dir: Folder for ``last.pt`` (resumable state) and ``weights.pt`` (best weights);
            None keeps everything in memory.
        progress: Show a tqdm bar over epochs.
        tensorboard_dir: Write TensorBoard scalars here (needs the ``tensorboard`` extra).
        stop_after_epochs: Run at most this many epochs in this call (to test resuming).

    Returns:
        The best model and the loss history. A training loss that turns NaN or inf ends the
        run at once, keeping the best weights so far (with a warning).

    Raises:
        TrainingError: No epoch reached a finite validation loss (the run diverged).
    """
    torch.set_num_threads(config.num_threads)
    generator = torch.Generator().manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    model = SocialSTGCNN(config.network, generator)
    optimizer = torch.optim.SGD(model.parameters(), lr=config.lr, momentum=config.momentum)
    train_data = WindowTensors.from_windows(train_windows, config.graph)
    val_data = WindowTensors.from_windows(val_windows, config.graph)
    history: list[dict[str, float]] = []
    best_val, best_epoch, start = float("inf"), -1, 0
    best_state = copy.deepcopy(model.state_dict())

    state_path = Path(out_dir) / STATE_FILE if out_dir is not None else None
    if state_path is not None and state_path.is_file():
        state = _load_state(state_path, config)
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        rng.bit_generator.state = state["rng"]
        best_state, best_val, best_epoch = (
            state["best_model"],
            state["best_val"],
            state["best_epoch"],
        )
        history, start = list(state["history"]), int(state["epoch"])

    writer = _tensorboard(tensorboard_dir)
    end = (
        config.epochs
        if stop_after_epochs is None
        else min(config.epochs, start + stop_after_epochs)
    )
    bar = _progress(range(start, end), progress, config)
    diverged = ""
    began = time.perf_counter()
    for epoch in bar:
        epoch_began = time.perf_counter()
        for group in optimizer.param_groups:
            group["lr"] = learning_rate(config, epoch)
        train_loss = _train_epoch(model, optimizer, train_data, config, rng)
        if not math.isfinite(train_loss):  # the weights are NaN/inf now and stay so
            diverged = f"the training loss became {train_loss} in epoch {epoch}"
            break
        val_loss = validation_loss(model, val_data, config.batch_size, config.mean_ade_weight)
        if val_loss < best_val:
            best_val, best_epoch = val_loss, epoch
            best_state = copy.deepcopy(model.state_dict())
        record = {
            "epoch": float(epoch),
            "train_loss": train_loss,
            "val_loss": val_loss,
            "lr": learning_rate(config, epoch),
            "seconds": time.perf_counter() - epoch_began,
        }
        history.append(record)
        if writer is not None:
            for key in ("train_loss", "val_loss", "lr"):
                writer.add_scalar(key, record[key], epoch)
        if hasattr(bar, "set_postfix"):
            bar.set_postfix(
                train=f"{train_loss:.3f}", val=f"{val_loss:.3f}", best=f"{best_val:.3f}"
            )
        if state_path is not None:
            _save_state(
                state_path,
                {
                    "config": config_to_dict(config),
                    "epoch": epoch + 1,
                    "model": model.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "rng": rng.bit_generator.state,
                    "best_model": best_state,
                    "best_val": best_val,
                    "best_epoch": best_epoch,
                    "history": history,
                },
            )
    seconds = time.perf_counter() - began
    if writer is not None:
        writer.close()
    settings = f"train.lr = {config.lr}, train.mean_ade_weight = {config.mean_ade_weight}"
    if best_epoch < 0 and (diverged or history):
        cause = diverged or f"no finite validation loss in {len(history)} epochs"
        raise TrainingError(f"training diverged: {cause} ({settings}); no weights were kept")
    if diverged:
        warnings.warn(
            f"training stopped: {diverged} ({settings}); keeping the weights of epoch {best_epoch}",
            stacklevel=2,
        )
    best = SocialSTGCNN(config.network)
    best.load_state_dict(best_state)
    best.eval()
    if out_dir is not None:
        write_weights(Path(out_dir) / WEIGHTS_FILE, best, config.graph)
    return TrainResult(best, best_val, best_epoch, history, seconds, start)


def _progress(epochs: range, enabled: bool, config: TrainConfig) -> Any:
    if not enabled:
        return epochs
    from tqdm.auto import tqdm

    label = f"{config.scene} {config.graph.graph}/{config.graph.kernel}"
    return tqdm(epochs, desc=label, unit="epoch", initial=epochs.start, total=config.epochs)


def _tensorboard(log_dir: str | os.PathLike[str] | None) -> Any:
    if log_dir is None:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as error:
        raise ConfigError(
            "TensorBoard logging needs the 'tensorboard' extra: "
            "pip install 'crowdnav-geo[tensorboard]'"
        ) from error
    return SummaryWriter(str(log_dir))
