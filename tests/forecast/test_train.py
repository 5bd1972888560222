"""Training: deterministic given a seed, resumable after an interruption, the reference schedule."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from crowdnav_geo.errors import CheckpointError, ConfigError, TrainingError
from crowdnav_geo.forecast.checkpoint import read_weights
from crowdnav_geo.forecast.train import STATE_FILE, WEIGHTS_FILE, TrainConfig, learning_rate, train
from tests.forecast.synthetic import synthetic_windows

TRAIN = synthetic_windows(np.random.default_rng(0), 60)
VAL = synthetic_windows(np.random.default_rng(1), 20)


def tiny(**overrides: object) -> TrainConfig:
    return TrainConfig(epochs=3, batch_size=16, **overrides)  # type: ignore[arg-type]


def weights_equal(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    return all(
        torch.equal(x, y)
        for x, y in zip(a.state_dict().values(), b.state_dict().values(), strict=True)
    )


def test_reference_schedule() -> None:
    config = TrainConfig()
    assert (config.epochs, config.batch_size, config.lr, config.momentum) == (250, 128, 0.01, 0.0)
    assert learning_rate(config, 149) == 0.01
    assert learning_rate(config, 150) == pytest.approx(0.002)


def test_same_seed_same_model_and_losses() -> None:
    a = train(tiny(seed=3), TRAIN, VAL, progress=False)
    b = train(tiny(seed=3), TRAIN, VAL, progress=False)
    c = train(tiny(seed=4), TRAIN, VAL, progress=False)
    assert weights_equal(a.model, b.model)
    assert [h["train_loss"] for h in a.history] == [h["train_loss"] for h in b.history]
    assert not weights_equal(a.model, c.model)
    assert a.history[-1]["train_loss"] < a.history[0]["train_loss"]  # it learns


def test_resume_equals_uninterrupted(tmp_path: Path) -> None:
    whole = train(tiny(), TRAIN, VAL, out_dir=tmp_path / "whole", progress=False)
    first = train(tiny(), TRAIN, VAL, out_dir=tmp_path / "cut", progress=False, stop_after_epochs=1)
    assert len(first.history) == 1 and (tmp_path / "cut" / STATE_FILE).is_file()
    rest = train(tiny(), TRAIN, VAL, out_dir=tmp_path / "cut", progress=False)
    assert rest.resumed_from == 1
    assert [h["val_loss"] for h in rest.history] == [h["val_loss"] for h in whole.history]
    assert weights_equal(rest.model, whole.model)
    loaded, _ = read_weights(tmp_path / "cut" / WEIGHTS_FILE)
    assert weights_equal(loaded, whole.model)


def test_resume_with_other_config_is_refused(tmp_path: Path) -> None:
    train(tiny(), TRAIN, VAL, out_dir=tmp_path, progress=False, stop_after_epochs=1)
    with pytest.raises(CheckpointError, match="different config"):
        train(tiny(lr=0.5), TRAIN, VAL, out_dir=tmp_path, progress=False)


def test_rotation_augmentation_and_random_batching_run() -> None:
    result = train(tiny(rotation_augment=True, batching="random"), TRAIN, VAL, progress=False)
    assert np.isfinite(result.best_val_loss)


def test_bad_config_and_missing_tensorboard(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ConfigError, match="epochs"):
        TrainConfig(epochs=0)
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # import now fails
    with pytest.raises(ConfigError, match="tensorboard"):
        train(tiny(), TRAIN, VAL, progress=False, tensorboard_dir="/tmp/unused")


def test_tensorboard_logs_are_written(tmp_path: Path) -> None:
    # The `tensorboard` extra is part of `.[all]`, which the README installs.
    train(tiny(), TRAIN, VAL, progress=False, tensorboard_dir=tmp_path / "tb")
    events = list((tmp_path / "tb").rglob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0


def test_a_diverging_run_raises_instead_of_keeping_its_initial_weights(tmp_path: Path) -> None:
    with pytest.raises(TrainingError, match=r"diverged.*lr = 1e\+30"):
        train(tiny(lr=1e30), TRAIN, VAL, out_dir=tmp_path, progress=False)
    assert not (tmp_path / WEIGHTS_FILE).exists()


def test_a_loss_that_diverges_later_keeps_the_best_weights(monkeypatch: pytest.MonkeyPatch) -> None:
    from crowdnav_geo.forecast import train as train_module

    real = train_module._train_epoch
    calls = []

    def diverge_in_epoch_2(*args: object) -> float:
        calls.append(1)
        loss = real(*args)  # type: ignore[arg-type]
        return float("nan") if len(calls) == 2 else loss

    monkeypatch.setattr(train_module, "_train_epoch", diverge_in_epoch_2)
    with pytest.warns(UserWarning, match="keeping the weights of epoch 0"):
        result = train(tiny(), TRAIN, VAL, progress=False)
    assert result.best_epoch == 0 and len(result.history) == 1  # stopped at once


def test_a_validation_loss_that_is_never_finite_raises(monkeypatch: pytest.MonkeyPatch) -> None:
    from crowdnav_geo.forecast import train as train_module

    monkeypatch.setattr(train_module, "validation_loss", lambda *args: float("nan"))
    with pytest.raises(TrainingError, match="no finite validation loss in 3 epochs"):
        train(tiny(), TRAIN, VAL, progress=False)
