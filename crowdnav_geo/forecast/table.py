"""The paper's Table 1 reproduced: every row trained and evaluated on the 5 leave-one-out splits.

Each (row, split) run lives in ``models/<split>-<graph>-<kernel>[-positions]/`` (weights + card);
baseline rows have a card only. :func:`run_table` trains what is missing (resuming interrupted
runs), and :func:`render_table` builds the markdown and JSON from whatever cards exist, beside the
paper's numbers and the reference measured on our hardware (``shared/spec/PAPER.md``).
"""

from __future__ import annotations

import json
import os
import shlex
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crowdnav_geo.forecast.cards import CARD_FILE, library_versions, training_card, write_card
from crowdnav_geo.forecast.graphs import GraphConfig
from crowdnav_geo.io import atomic_write_json, atomic_write_text

SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")
Pair = tuple[float, float]


@dataclass(frozen=True)
class TableRow:
    """One row of the table.

    Attributes:
        name: Label in the table.
        graph: Neighbourhood name, or None for a baseline forecaster.
        kernel: Kernel name.
        kernel_on: ``displacements`` or ``positions``.
        forecaster: Registry name of a baseline (when ``graph`` is None).
        paper: The paper's (ADE, FDE) per split, if the paper has this row.
        rotation_augment: Train with random rotations (our extra rows).
    """

    name: str
    graph: str | None = None
    kernel: str = "inverse"
    kernel_on: str = "displacements"
    forecaster: str | None = None
    paper: dict[str, Pair] | None = None
    rotation_augment: bool = False

    @property
    def key(self) -> str:
        """Folder stem: ``<graph>-<kernel>[-positions][-rot]`` or the baseline name."""
        if self.graph is None:
            assert self.forecaster is not None
            return self.forecaster
        key = f"{self.graph}-{self.kernel}"
        if self.kernel_on != "displacements":
            key += f"-{self.kernel_on}"
        return key + ("-rot" if self.rotation_augment else "")


def _paper(*pairs: Pair) -> dict[str, Pair]:
    return dict(zip(SPLITS, pairs, strict=True))


#: The paper's Table 1 (shared/spec/PAPER.md).
PAPER_SOCIAL_STGCNN = _paper((0.64, 1.11), (0.49, 0.85), (0.44, 0.79), (0.34, 0.53), (0.30, 0.48))
#: The reference's shipped checkpoints measured on a 2-core CPU (HOTEL FDE 0.66-0.69: midpoint).
REFERENCE_MEASURED = _paper((0.73, 1.20), (0.41, 0.675), (0.49, 0.91), (0.33, 0.52), (0.30, 0.48))
PAPER_AVERAGE = {"Social-STGCNN": (0.44, 0.75), "best": (0.43, 0.73)}

#: The AVG column as the paper prints it (its rounding differs from the mean of its cells).
PAPER_STATED_AVERAGE: dict[str, Pair] = {
    "complete-inverse": (0.44, 0.75),
    "view-inverse": (0.43, 0.73),
    "view-inverse-positions": (0.43, 0.73),
    "view_thresh-inverse": (0.44, 0.80),
    "approach-inverse": (0.46, 0.75),
    "approach_literal-inverse": (0.46, 0.75),
    "view_approach-inverse": (0.44, 0.77),
    "view-exp": (0.51, 0.88),
    "view_thresh-exp": (0.47, 0.80),
    "approach-exp": (0.47, 0.74),
    "approach_literal-exp": (0.47, 0.74),
    "view_approach-exp": (0.47, 0.81),
}

ROWS: tuple[TableRow, ...] = (
    TableRow("Social-STGCNN (complete, K1)", "complete", "inverse", paper=PAPER_SOCIAL_STGCNN),
    TableRow(
        "G1 view, K1",
        "view",
        "inverse",
        paper=_paper((0.64, 1.09), (0.41, 0.63), (0.45, 0.85), (0.35, 0.59), (0.30, 0.50)),
    ),
    TableRow(
        "G2 view+thresh, K1",
        "view_thresh",
        "inverse",
        paper=_paper((0.76, 1.48), (0.40, 0.69), (0.45, 0.85), (0.33, 0.52), (0.29, 0.47)),
    ),
    TableRow(
        "G3 approach (text), K1",
        "approach",
        "inverse",
        paper=_paper((0.82, 1.29), (0.39, 0.58), (0.46, 0.868), (0.34, 0.53), (0.30, 0.50)),
    ),
    TableRow(
        "G3 approach (formula), K1",
        "approach_literal",
        "inverse",
        paper=_paper((0.82, 1.29), (0.39, 0.58), (0.46, 0.868), (0.34, 0.53), (0.30, 0.50)),
    ),
    TableRow(
        "G4 view+approach, K1",
        "view_approach",
        "inverse",
        paper=_paper((0.75, 1.37), (0.38, 0.57), (0.47, 0.88), (0.34, 0.57), (0.30, 0.50)),
    ),
    TableRow(
        "G1 view, K2",
        "view",
        "exp",
        paper=_paper((0.80, 1.54), (0.47, 0.77), (0.46, 0.84), (0.37, 0.58), (0.43, 0.67)),
    ),
    TableRow(
        "G2 view+thresh, K2",
        "view_thresh",
        "exp",
        paper=_paper((0.80, 1.40), (0.47, 0.77), (0.45, 0.82), (0.32, 0.53), (0.27, 0.45)),
    ),
    TableRow(
        "G3 approach (text), K2",
        "approach",
        "exp",
        paper=_paper((0.86, 1.37), (0.34, 0.47), (0.47, 0.86), (0.36, 0.56), (0.28, 0.46)),
    ),
    TableRow(
        "G3 approach (formula), K2",
        "approach_literal",
        "exp",
        paper=_paper((0.86, 1.37), (0.34, 0.47), (0.47, 0.86), (0.36, 0.56), (0.28, 0.46)),
    ),
    TableRow(
        "G4 view+approach, K2",
        "view_approach",
        "exp",
        paper=_paper((0.76, 1.36), (0.47, 0.83), (0.48, 0.88), (0.33, 0.52), (0.30, 0.48)),
    ),
    TableRow(
        "G1 view, K1 on positions (the paper's text)",
        "view",
        "inverse",
        "positions",
        paper=_paper((0.64, 1.09), (0.41, 0.63), (0.45, 0.85), (0.35, 0.59), (0.30, 0.50)),
    ),
    TableRow("Constant velocity", forecaster="constant_velocity"),
    TableRow("Linear (least squares)", forecaster="linear"),
    TableRow("Ours: fov, K1", "fov", "inverse"),
    TableRow(
        "Ours: complete, K1, rotation augmentation", "complete", "inverse", rotation_augment=True
    ),
)


def row_by_key(key: str) -> TableRow:
    """The row whose :attr:`TableRow.key` is ``key``."""
    for row in ROWS:
        if row.key == key:
            return row
    raise KeyError(f"unknown table row {key!r}; valid: {', '.join(r.key for r in ROWS)}")


def run_dir(models_dir: str | os.PathLike[str], split: str, row: TableRow) -> Path:
    """``models/<split>-<row key>``."""
    return Path(models_dir) / f"{split}-{row.key}"


def read_card(folder: Path) -> dict[str, Any] | None:
    """The card in ``folder``, or None."""
    path = folder / CARD_FILE
    if not path.is_file():
        return None
    return dict(json.loads(path.read_text()))


def run_row(
    row: TableRow,
    split: str,
    models_dir: str | os.PathLike[str],
    epochs: int = 250,
    seed: int = 0,
    num_threads: int = 1,
    root: str | os.PathLike[str] | None = None,
    progress: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Train (if a GNN row) and evaluate one row on one split; write its card.

    Returns:
        The card (with ``metrics.test`` from :func:`~crowdnav_geo.forecast.evaluate.evaluate`).
    """
    from crowdnav_geo.forecast.base import make_forecaster
    from crowdnav_geo.forecast.datasets import split_windows
    from crowdnav_geo.forecast.evaluate import evaluate
    from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster
    from crowdnav_geo.forecast.train import STATE_FILE, TrainConfig, train

    folder = run_dir(models_dir, split, row)
    command = command or shlex.join(["crowdgeo", *sys.argv[1:]])
    test = split_windows(split, "test", root)
    if row.graph is None:
        assert row.forecaster is not None
        metrics = evaluate(make_forecaster(row.forecaster), test)
        card = {
            "schema": 1,
            "kind": "baseline",
            "forecaster": row.forecaster,
            "split": split,
            "row": row.name,
            "command": command,
            "seed": None,
            "config": {},
            "metrics": {"test": metrics},
            "versions": library_versions(),
        }
        write_card(folder, card)
        return card
    config = TrainConfig(
        scene=split,
        epochs=epochs,
        seed=seed,
        num_threads=num_threads,
        rotation_augment=row.rotation_augment,
        graph=GraphConfig(graph=row.graph, kernel=row.kernel, kernel_on=row.kernel_on),  # type: ignore[arg-type]
    )
    train_windows = split_windows(split, "train", root)
    val_windows = split_windows(split, "val", root)
    result = train(config, train_windows, val_windows, out_dir=folder, progress=progress)
    metrics = evaluate(GNNForecaster.from_model(result.model, config.graph), test)
    card = training_card(
        config,
        result,
        f"{split} train: train/*_train.txt of the other scenes ({len(train_windows)} windows)",
        f"{split} val: val/*_val.txt of the other scenes ({len(val_windows)} windows)",
        command,
        {"test": metrics},
    )
    card.update({"split": split, "row": row.name})
    write_card(folder, card)
    (folder / STATE_FILE).unlink(missing_ok=True)  # finished: keep only weights + card in git
    return card


def run_table(
    models_dir: str | os.PathLike[str],
    rows: Sequence[TableRow] = ROWS,
    splits: Sequence[str] = SPLITS,
    epochs: int = 250,
    retrain: bool = False,
    on_done: Callable[[TableRow, str, dict[str, Any]], None] | None = None,
    **kwargs: Any,
) -> None:
    """Run every (row, split) that has no finished card with ``epochs`` (or all, ``retrain``)."""
    for row in rows:
        for split in splits:
            card = read_card(run_dir(models_dir, split, row))
            done = card is not None and (row.graph is None or card.get("epochs_run") == epochs)
            if done and not retrain:
                continue
            card = run_row(row, split, models_dir, epochs=epochs, **kwargs)
            if on_done is not None:
                on_done(row, split, card)


def _cell(pair: Pair | None) -> str:
    return "-" if pair is None else f"{pair[0]:.2f}/{pair[1]:.2f}"


def _average(values: dict[str, Pair]) -> Pair | None:
    if not all(s in values for s in SPLITS):
        return None
    return (
        sum(values[s][0] for s in SPLITS) / len(SPLITS),
        sum(values[s][1] for s in SPLITS) / len(SPLITS),
    )


def collect_results(models_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """All measured rows from the cards under ``models_dir``."""
    rows = []
    for row in ROWS:
        measured: dict[str, Pair] = {}
        details: dict[str, Any] = {}
        for split in SPLITS:
            card = read_card(run_dir(models_dir, split, row))
            if card is None:
                continue
            test = card["metrics"]["test"]
            measured[split] = (test["ade"]["mean"], test["fde"]["mean"])
            details[split] = {
                "ade": test["ade"],
                "fde": test["fde"],
                "ade_mean_forecast": test["ade_mean_forecast"],
                "fde_mean_forecast": test["fde_mean_forecast"],
                "nll": test["nll"],
                "epochs": card.get("epochs_run"),
                "train_seconds": card.get("train_seconds"),
            }
        rows.append(
            {
                "row": row.name,
                "key": row.key,
                "measured": measured,
                "measured_average": _average(measured),
                "paper": row.paper,
                "paper_average": PAPER_STATED_AVERAGE.get(row.key)
                or (_average(row.paper) if row.paper else None),
                "details": details,
            }
        )
    return {
        "splits": list(SPLITS),
        "rows": rows,
        "reference_measured": REFERENCE_MEASURED,
        "reference_measured_average": _average(REFERENCE_MEASURED),
        "metric": "best-of-20 ADE/FDE [m], mean over sampling seeds 0, 1, 2",
    }


def render_markdown(results: dict[str, Any]) -> str:
    """The markdown table of :func:`collect_results`."""
    header = "| method | " + " | ".join(s.upper() for s in SPLITS) + " | AVG | epochs |"
    lines = [
        "# Forecaster table (ETH/UCY leave-one-out, best-of-20 ADE/FDE in m)",
        "",
        "Measured rows: mean over sampling seeds 0, 1, 2; `-` = not run yet. Paper rows are the",
        "paper's Table 1; the reference row is Social-STGCNN's shipped checkpoints measured on a",
        "2-core CPU (shared/spec/PAPER.md). Kernels are computed on displacements (the reference",
        "code's behaviour) unless the row says positions. Regenerate: `crowdgeo forecast table`.",
        "",
        header,
        "|" + "---|" * (len(SPLITS) + 3),
        "| Social-STGCNN, reference checkpoints measured | "
        + " | ".join(_cell(REFERENCE_MEASURED[s]) for s in SPLITS)
        + f" | {_cell(_average(REFERENCE_MEASURED))} | - |",
    ]
    for row in results["rows"]:
        measured = row["measured"]
        epochs = sorted({d["epochs"] for d in row["details"].values() if d["epochs"]})
        cells = " | ".join(_cell(measured.get(s)) for s in SPLITS)
        avg = _cell(row["measured_average"])
        epochs_text = ",".join(str(e) for e in epochs) or "-"
        lines.append(f"| {row['row']} (ours) | {cells} | {avg} | {epochs_text} |")
        if row["paper"]:
            paper_cells = " | ".join(_cell(row["paper"][s]) for s in SPLITS)
            lines.append(
                f"| {row['row']} (paper) | {paper_cells} | {_cell(row['paper_average'])} | 250 |"
            )
    return "\n".join(lines) + "\n"


def render_table(
    models_dir: str | os.PathLike[str], out_md: str | os.PathLike[str]
) -> dict[str, Any]:
    """Write ``out_md`` and the JSON beside it (same stem); return the results."""
    results = collect_results(models_dir)
    atomic_write_text(out_md, render_markdown(results))
    atomic_write_json(Path(out_md).with_suffix(".json"), results)
    return results
