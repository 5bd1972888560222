"""The table's resampling rows: trained runs evaluated again with step-correlated samples.

A resampling row (:attr:`~crowdnav_geo.forecast.table.TableRow.resamples`) trains nothing. For
each split and training seed it loads the weights of its source row's run, fits the AR(1)
correlation of consecutive steps' noise on that split's validation windows
(:func:`~crowdnav_geo.forecast.correlated.fit_step_correlation`) and evaluates the test windows
with it. The mean forecast is the source run's; only the best-of-20 samples differ. The card
names the source weights' SHA-256, so a retrained source makes the card stale.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from crowdnav_geo.data.fetch import file_sha256
from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast.cards import library_versions, write_card
from crowdnav_geo.forecast.correlated import ar1_log_likelihood
from crowdnav_geo.forecast.train import WEIGHTS_FILE

if TYPE_CHECKING:
    from crowdnav_geo.forecast.table import TableRow

#: Card entries copied from the source run (its training and validation facts).
COPIED = ("forecaster", "config", "best_epoch", "best_val_loss", "epochs_run", "train_seconds")


def source_folder(row: TableRow, folder: Path, split: str, seed: int) -> Path:
    """The source run's folder beside ``folder`` (both under the same models directory)."""
    from crowdnav_geo.forecast.table import row_by_key, run_dir

    assert row.resamples is not None
    return run_dir(folder.parent, split, row_by_key(row.resamples), seed)


def source_unchanged(card: dict[str, Any], folder: Path) -> bool:
    """Whether the weights that ``card`` (a resampling run in ``folder``) evaluated are there."""
    source = card.get("source") or {}
    weights = folder.parent / str(source.get("run", "")) / WEIGHTS_FILE
    return weights.is_file() and file_sha256(weights) == source.get("weights_sha256")


def likelihood_gain(residuals: np.ndarray, rho: float) -> float:
    """Nats per residual (step and axis) that AR(1) noise of ``rho`` gains over independence."""
    ar1, independent = ar1_log_likelihood(residuals, np.array([rho, 0.0]))
    return float(ar1 - independent) / residuals[:, 1:].size


def resample_run(
    row: TableRow,
    split: str,
    folder: Path,
    seed: int,
    epochs: int,
    root: str | None,
    command: str,
) -> dict[str, Any]:
    """Evaluate the source run of ``(split, seed)`` with fitted step correlation; write a card.

    Raises:
        ConfigError: The source run is missing or not current (train its row first).
    """
    import torch

    from crowdnav_geo.forecast.base import make_forecaster
    from crowdnav_geo.forecast.correlated import fit_step_correlation
    from crowdnav_geo.forecast.datasets import split_windows
    from crowdnav_geo.forecast.evaluate import (
        collect_forecasts,
        evaluate_forecasts,
        whitened_residuals,
    )
    from crowdnav_geo.forecast.graphs import GRAPH_NUMERICS
    from crowdnav_geo.forecast.table import is_current, read_card, row_by_key

    torch.set_num_threads(1)
    assert row.resamples is not None
    source_row = row_by_key(row.resamples)
    source_dir = source_folder(row, folder, split, seed)
    source_card = read_card(source_dir)
    if not is_current(source_card, source_row, epochs) or not (source_dir / WEIGHTS_FILE).is_file():
        raise ConfigError(
            f"table row {row.key!r} evaluates the run in {source_dir}, which has no current "
            f"card and weights: run `crowdgeo forecast table --rows {source_row.key}` first"
        )
    assert source_card is not None
    weights = source_dir / WEIGHTS_FILE
    forecaster = make_forecaster(source_card["forecaster"], checkpoint=str(weights))
    validation = whitened_residuals(
        collect_forecasts(forecaster, split_windows(split, "val", root))
    )
    rho = fit_step_correlation(validation)
    test_windows = split_windows(split, "test", root)
    test_forecasts = collect_forecasts(forecaster, test_windows)  # once, for both uses
    metrics = {
        **evaluate_forecasts(test_forecasts, step_correlation=rho),
        "windows": len(test_windows),
    }
    test = whitened_residuals(test_forecasts)
    card: dict[str, Any] = {
        "schema": 1,
        "kind": "resampled",
        **{key: source_card.get(key) for key in COPIED},
        "split": split,
        "seed": seed,
        "row": row.name,
        "row_key": row.key,
        "command": command,
        "source": {
            "row_key": source_row.key,
            "run": source_dir.name,
            "weights_sha256": file_sha256(weights),
        },
        "step_correlation": {
            "value": rho,
            "fitted_on": f"{split} val",
            "method": "AR(1) maximum likelihood of the whitened residuals",
            "log_likelihood_gain": {
                "val": likelihood_gain(validation, rho),
                "test": likelihood_gain(test, rho),
            },
        },
        "graph_numerics": GRAPH_NUMERICS,
        "metrics": {"test": metrics},
        "versions": library_versions(),
    }
    write_card(folder, card)
    return card
