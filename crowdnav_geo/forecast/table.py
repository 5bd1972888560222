"""The paper's Table 1 reproduced: every row trained over seeds on the 5 leave-one-out splits.

Each (row, split, training seed) run lives in ``models/<split>-<row key>-seed<k>/`` (weights +
card); a deterministic baseline row has one card in ``models/<split>-<row key>/``. A run is a
:class:`~crowdnav_geo.scaleout.Trial` of :func:`run_trial`, so :func:`run_table` runs the missing
ones on local processes or a Ray cluster and resumes interrupted runs. :func:`render_table` builds
the markdown and JSON from whatever current cards exist, beside the paper's numbers and the
reference measured on our hardware. Cards of runs built before the exact graphs (no
``graph_numerics`` entry) are stale and never shown.
"""

from __future__ import annotations

import json
import os
import shlex
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast.cards import CARD_FILE, library_versions, training_card, write_card
from crowdnav_geo.forecast.graphs import GRAPH_NUMERICS, GraphConfig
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
        train_overrides: :class:`~crowdnav_geo.forecast.train.TrainConfig` overrides (nested
            dicts for sub-configs), e.g. ``{"rotation_augment": True}`` or the loop variant's
            ``{"network": {"residual_cv": True}, "mean_ade_weight": 1.0}``.
        tag: Suffix of :attr:`key` naming the overrides (required when there are overrides
            or ``resamples``).
        seeds: Training seeds 0 .. seeds-1 (ignored by deterministic baselines).
        resamples: Key of a trained row whose runs this row evaluates again, drawing the
            best-of-20 samples with step-correlated noise fitted on each run's validation
            windows (:mod:`~crowdnav_geo.forecast.table_resample`); it trains nothing itself.
    """

    name: str
    graph: str | None = None
    kernel: str = "inverse"
    kernel_on: str = "displacements"
    forecaster: str | None = None
    paper: dict[str, Pair] | None = None
    train_overrides: dict[str, Any] = field(default_factory=dict)
    tag: str = ""
    seeds: int = 3
    resamples: str | None = None

    def __post_init__(self) -> None:
        if self.graph is None and self.forecaster is None:
            raise ConfigError(f"table row {self.name!r}: needs a graph or a baseline forecaster")
        if (self.train_overrides or self.resamples) and not self.tag:
            raise ConfigError(f"table row {self.name!r}: train_overrides need a tag")
        if self.resamples is not None and self.graph is None:
            raise ConfigError(f"table row {self.name!r}: only a trained row can be resampled")
        if self.seeds < 1:
            raise ConfigError(f"table row {self.name!r}: seeds must be >= 1, got {self.seeds}")

    @property
    def trained(self) -> bool:
        """Whether the row trains a network (else a deterministic baseline, one run)."""
        return self.graph is not None

    @property
    def key(self) -> str:
        """Folder stem: ``<graph>-<kernel>[-positions][-<tag>]`` or the baseline name."""
        if self.graph is None:
            assert self.forecaster is not None
            return self.forecaster
        key = f"{self.graph}-{self.kernel}"
        if self.kernel_on != "displacements":
            key += f"-{self.kernel_on}"
        return key + (f"-{self.tag}" if self.tag else "")

    @property
    def seed_list(self) -> tuple[int | None, ...]:
        """The training seeds of the row; ``(None,)`` for a baseline."""
        return tuple(range(self.seeds)) if self.trained else (None,)

    def train_config(self, split: str, seed: int, epochs: int = 250) -> Any:
        """The :class:`~crowdnav_geo.forecast.train.TrainConfig` of one run."""
        from crowdnav_geo.config import apply_overrides
        from crowdnav_geo.forecast.train import TrainConfig

        assert self.graph is not None
        base = TrainConfig(
            scene=split,
            epochs=epochs,
            seed=seed,
            num_threads=1,
            graph=GraphConfig(graph=self.graph, kernel=self.kernel, kernel_on=self.kernel_on),  # type: ignore[arg-type]
        )
        return apply_overrides(base, self.train_overrides, where=f"table row {self.key}")


def _paper(*pairs: Pair) -> dict[str, Pair]:
    return dict(zip(SPLITS, pairs, strict=True))


#: The paper's Table 1.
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

#: Scale augmentation of our rows: every window scaled by a factor uniform in [0.8, 1.2].
SCALE_HALF_WIDTH = 0.2


def _residual_network(cv_fraction: float = 1.0) -> dict[str, Any]:
    """Network overrides: the residual from ``cv_fraction`` of constant velocity.

    The default fraction is left out, so the older rows' configs stay as they were.
    """
    if cv_fraction == 1.0:
        return {"residual_cv": True}
    return {"residual_cv": True, "cv_fraction": cv_fraction}


def _mean_ade_rotation(
    weight: float, residual: bool = False, cv_fraction: float = 1.0
) -> dict[str, Any]:
    """Train overrides: NLL + ``weight`` x mean ADE with rotation, optionally residual from CV.

    Args:
        weight: The mean-ADE term's weight [nats per m].
        residual: Predict the residual from (a fraction of) constant velocity.
        cv_fraction: That fraction (with ``residual``).
    """
    overrides: dict[str, Any] = {"mean_ade_weight": weight, "rotation_augment": True}
    if residual:
        overrides["network"] = _residual_network(cv_fraction)
    return overrides


def _loop_variant(cv_fraction: float = 1.0, **augmentation: Any) -> dict[str, Any]:
    """Train overrides of the loop variant (residual from CV, NLL + 1.0 x mean ADE), plus more.

    Args:
        cv_fraction: Share of constant velocity the residual is added to (1.0: the loop variant).
        **augmentation: More :class:`~crowdnav_geo.forecast.train.TrainConfig` overrides.
    """
    return {"network": _residual_network(cv_fraction), "mean_ade_weight": 1.0, **augmentation}


_TRAINED_ROWS: tuple[TableRow, ...] = (
    TableRow(
        "Social-STGCNN (complete, K1)",
        "complete",
        "inverse",
        paper=PAPER_SOCIAL_STGCNN,
        seeds=5,
    ),
    TableRow(
        "Social-STGCNN (complete, K1), the reference's random batches",
        "complete",
        "inverse",
        train_overrides={"batching": "random_chunked"},
        tag="randbatch",
    ),
    TableRow(
        "G1 view, K1",
        "view",
        "inverse",
        paper=_paper((0.64, 1.09), (0.41, 0.63), (0.45, 0.85), (0.35, 0.59), (0.30, 0.50)),
        seeds=5,  # the paper's best row
    ),
    TableRow(
        "G2 view+thresh, K1",
        "view_thresh",
        "inverse",
        paper=_paper((0.76, 1.48), (0.40, 0.69), (0.45, 0.85), (0.33, 0.52), (0.29, 0.47)),
        seeds=5,  # the best paper-graph row over seeds 0-2 (0.450/0.772)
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
        seeds=5,  # next to G2, the best paper-graph rows over seeds 0-2 (0.458/0.778)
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
        seeds=5,  # level with the best paper-graph rows over seeds 0-2 (0.451/0.770)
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
        seeds=5,  # level with the best paper-graph rows over seeds 0-2 (0.451/0.768)
    ),
    TableRow("Constant velocity", forecaster="constant_velocity"),
    TableRow("Linear (least squares)", forecaster="linear"),
    TableRow("Ours: fov, K1", "fov", "inverse"),
    TableRow(
        "Ours: complete, K1, rotation augmentation",
        "complete",
        "inverse",
        train_overrides={"rotation_augment": True},
        tag="rot",
    ),
    TableRow(
        "Ours: complete, K1, flip augmentation",
        "complete",
        "inverse",
        train_overrides={"flip_augment": True},
        tag="flip",
    ),
    TableRow(
        "Ours: complete, K1, scale augmentation (x0.8-1.2)",
        "complete",
        "inverse",
        train_overrides={"scale_augment": SCALE_HALF_WIDTH},
        tag="scale",
    ),
    TableRow(
        "Ours: complete, K1, rotation + flip + scale",
        "complete",
        "inverse",
        train_overrides={
            "rotation_augment": True,
            "flip_augment": True,
            "scale_augment": SCALE_HALF_WIDTH,
        },
        tag="rfs",
    ),
    TableRow(
        "Ours: loop variant (residual from CV, NLL + 1.0 x mean ADE), complete, K1",
        "complete",
        "inverse",
        train_overrides=_loop_variant(),
        tag="loop1",
    ),
    TableRow(
        "Ours: loop variant + rotation augmentation, complete, K1",
        "complete",
        "inverse",
        train_overrides=_loop_variant(rotation_augment=True),
        tag="loop1-rot",
        seeds=5,
    ),
    TableRow(
        "Ours: loop variant + rotation + flip + scale, complete, K1",
        "complete",
        "inverse",
        train_overrides=_loop_variant(
            rotation_augment=True, flip_augment=True, scale_augment=SCALE_HALF_WIDTH
        ),
        tag="loop1-rfs",
    ),
    TableRow(
        "Ours: loop variant + rotation augmentation, G1 view, K1",
        "view",
        "inverse",
        train_overrides=_loop_variant(rotation_augment=True),
        tag="loop1-rot",
        seeds=5,  # best ADE with all of CV (seeds 0-4: 0.397/0.749; on complete 0.403/0.755)
    ),
    TableRow(
        "Ours: loop variant from half of CV + rotation augmentation, complete, K1",
        "complete",
        "inverse",
        train_overrides=_loop_variant(cv_fraction=0.5, rotation_augment=True),
        tag="loop1-half-rot",
        seeds=5,  # level with our best ADE over seeds 0-2 (0.397/0.701); seeds 0-4: 0.401/0.709
    ),
    TableRow(
        "Ours: loop variant from half of CV + rotation augmentation, G1 view, K1",
        "view",
        "inverse",
        train_overrides=_loop_variant(cv_fraction=0.5, rotation_augment=True),
        tag="loop1-half-rot",
        seeds=5,  # seeds 0-4: 0.385/0.679 (the moonshot); seeds 5-9: 0.395/0.706 (not)
    ),
    TableRow(
        "Ours: residual from half of CV, NLL + 3.0 x mean ADE + rotation augmentation, "
        "complete, K1",
        "complete",
        "inverse",
        train_overrides=_mean_ade_rotation(3.0, residual=True, cv_fraction=0.5),
        tag="loop3-half-rot",
    ),
    TableRow(
        "Ours: residual from CV (NLL only) + rotation augmentation, complete, K1",
        "complete",
        "inverse",
        train_overrides={"network": {"residual_cv": True}, "rotation_augment": True},
        tag="rescv-rot",
    ),
    TableRow(
        "Ours: residual from CV, NLL + 3.0 x mean ADE + rotation augmentation, complete, K1",
        "complete",
        "inverse",
        train_overrides=_mean_ade_rotation(3.0, residual=True),
        tag="loop3-rot",
    ),
    TableRow(
        "Ours: NLL + 1.0 x mean ADE + rotation augmentation (no residual), complete, K1",
        "complete",
        "inverse",
        train_overrides=_mean_ade_rotation(1.0),
        tag="ade-rot",
    ),
    TableRow(
        "Ours: NLL + 3.0 x mean ADE + rotation augmentation (no residual), complete, K1",
        "complete",
        "inverse",
        train_overrides=_mean_ade_rotation(3.0),
        tag="ade3-rot",
        seeds=5,  # our best FDE (seeds 0-4: 0.428/0.652); weight 10 diverged in 6 of 10 runs
    ),
)


def _step_correlated(source: TableRow) -> TableRow:
    """The row that evaluates ``source``'s runs with step-correlated best-of-20 samples."""
    return TableRow(
        f"{source.name}, sampled with step-correlated noise (AR(1), fitted on validation)",
        source.graph,
        source.kernel,
        source.kernel_on,
        tag=f"{source.tag}-ar1" if source.tag else "ar1",
        seeds=source.seeds,
        resamples=source.key,
    )


#: Rows evaluated again with step-correlated samples: the Social-STGCNN row, the paper's best
#: graph, our best ADE row and our best FDE row.
STEP_CORRELATED = (
    "complete-inverse",
    "view-inverse",
    "view-inverse-loop1-half-rot",
    "complete-inverse-ade3-rot",
)

ROWS: tuple[TableRow, ...] = (
    *_TRAINED_ROWS,
    *(_step_correlated(row) for row in _TRAINED_ROWS if row.key in STEP_CORRELATED),
)


def row_by_key(key: str) -> TableRow:
    """The row whose :attr:`TableRow.key` is ``key``."""
    for row in ROWS:
        if row.key == key:
            return row
    raise KeyError(f"unknown table row {key!r}; valid: {', '.join(r.key for r in ROWS)}")


def run_dir(
    models_dir: str | os.PathLike[str], split: str, row: TableRow, seed: int | None = None
) -> Path:
    """``models/<split>-<row key>-seed<k>``, or ``models/<split>-<row key>`` for a baseline."""
    suffix = "" if seed is None or not row.trained else f"-seed{seed}"
    return Path(models_dir) / f"{split}-{row.key}{suffix}"


def read_card(folder: Path) -> dict[str, Any] | None:
    """The card in ``folder``, or None."""
    path = folder / CARD_FILE
    if not path.is_file():
        return None
    return dict(json.loads(path.read_text()))


def is_current(
    card: dict[str, Any] | None, row: TableRow, epochs: int = 250, folder: Path | None = None
) -> bool:
    """Whether ``card`` is a finished run of ``row`` with today's graphs and ``epochs`` epochs.

    A resampling row's card (in ``folder``) must also name the weights its source run has now.
    """
    if card is None:
        return False
    if not row.trained:
        return True
    if card.get("graph_numerics") != GRAPH_NUMERICS or card.get("epochs_run") != epochs:
        return False
    if row.resamples is not None and folder is not None:
        from crowdnav_geo.forecast.table_resample import source_unchanged

        return source_unchanged(card, folder)
    return True


def run_trial(
    row: str,
    split: str,
    output_dir: str,
    seed: int | None = None,
    epochs: int = 250,
    root: str | None = None,
    progress: bool = False,
    command: str | None = None,
) -> dict[str, Any]:
    """Train (a GNN row) and evaluate one row on one split with one seed; write its card.

    The function of the table's trials: resumes from ``output_dir/last.pt`` and writes
    ``weights.pt`` and ``card.json`` (last) into ``output_dir``.

    Args:
        row: The row's :attr:`TableRow.key`.
        split: Held-out scene.
        output_dir: The run's folder.
        seed: Training seed (None for a baseline).
        epochs: Training epochs.
        root: ETH/UCY folder (default: ``$CROWDGEO_DATA``).
        progress: Show a tqdm bar.
        command: The command recorded in the card.

    Returns:
        The card (with ``metrics.test`` from :func:`~crowdnav_geo.forecast.evaluate.evaluate`).
    """
    import torch

    from crowdnav_geo.forecast.base import make_forecaster
    from crowdnav_geo.forecast.datasets import split_windows
    from crowdnav_geo.forecast.evaluate import evaluate
    from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster
    from crowdnav_geo.forecast.train import STATE_FILE, train

    torch.set_num_threads(1)
    table_row = row_by_key(row)
    folder = Path(output_dir)
    command = command or shlex.join(["crowdgeo", *sys.argv[1:]])
    if table_row.resamples is not None:
        from crowdnav_geo.forecast.table_resample import resample_run

        if seed is None:
            raise ConfigError(f"table row {row!r} resamples trained runs: give a training seed")
        return resample_run(table_row, split, folder, seed, epochs, root, command)
    test = split_windows(split, "test", root)
    if not table_row.trained:
        assert table_row.forecaster is not None
        metrics = evaluate(make_forecaster(table_row.forecaster), test)
        card = {
            "schema": 1,
            "kind": "baseline",
            "forecaster": table_row.forecaster,
            "split": split,
            "row": table_row.name,
            "row_key": table_row.key,
            "command": command,
            "seed": None,
            "config": {},
            "metrics": {"test": metrics},
            "versions": library_versions(),
        }
        write_card(folder, card)
        return card
    if seed is None:
        raise ConfigError(f"table row {row!r} trains a network: give a training seed")
    config = table_row.train_config(split, seed, epochs)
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
    card.update(
        {"split": split, "row": table_row.name, "row_key": table_row.key},
        graph_numerics=GRAPH_NUMERICS,
    )
    (folder / STATE_FILE).unlink(missing_ok=True)  # finished: keep only weights + card in git
    write_card(folder, card)
    return card


@dataclass(frozen=True)
class TrialSpec:
    """One run of the table as a trial: ``func(**kwargs, output_dir=output_dir)``.

    The same fields as :class:`crowdnav_geo.scaleout.Trial`.
    """

    key: str
    func: str
    kwargs: dict[str, Any]
    output_dir: str


TRIAL_FUNC = "crowdnav_geo.forecast.table:run_trial"


def table_trials(
    models_dir: str | os.PathLike[str],
    rows: Sequence[TableRow] = ROWS,
    splits: Sequence[str] = SPLITS,
    epochs: int = 250,
    seeds: Sequence[int] | None = None,
    root: str | os.PathLike[str] | None = None,
    command: str | None = None,
) -> list[TrialSpec]:
    """Every (row, split, seed) run of the table, seed-major (all splits of seed 0 first).

    Args:
        models_dir: Parent of the run folders.
        rows: Which rows.
        splits: Which splits.
        epochs: Training epochs.
        seeds: Restrict to these training seeds (default: each row's own 0 .. seeds-1).
        root: ETH/UCY folder.
        command: The command recorded in the cards.
    """
    trials = []
    most = max((r.seeds for r in rows), default=1)
    for seed_index in range(most):
        for row in rows:
            for split in splits:
                seed = row.seed_list[seed_index] if seed_index < len(row.seed_list) else -1
                if seed == -1 or (seeds is not None and seed is not None and seed not in seeds):
                    continue
                kwargs: dict[str, Any] = {"row": row.key, "split": split, "seed": seed}
                kwargs.update({"epochs": epochs, "command": command})
                if root is not None:
                    kwargs["root"] = str(root)
                suffix = "" if seed is None else f"/seed{seed}"
                trials.append(
                    TrialSpec(
                        f"{split}/{row.key}{suffix}",
                        TRIAL_FUNC,
                        kwargs,
                        str(run_dir(models_dir, split, row, seed)),
                    )
                )
    return trials


def pending_trials(
    trials: Sequence[TrialSpec], retrain: bool = False, dry_run: bool = False
) -> list[TrialSpec]:
    """The trials without a current card (all of them with ``retrain``).

    A stale card (another epoch count, or graphs from before the exact-graph fix) is removed so
    that the run is made again (unless ``dry_run``); resumable state (``last.pt``) is kept.
    """
    todo = []
    for trial in trials:
        folder = Path(trial.output_dir)
        row = row_by_key(trial.kwargs["row"])
        card = read_card(folder)
        if not retrain and is_current(card, row, trial.kwargs["epochs"], folder):
            continue
        if card is not None and not dry_run:
            (folder / CARD_FILE).unlink()
        todo.append(trial)
    return todo


def run_table(
    models_dir: str | os.PathLike[str],
    rows: Sequence[TableRow] = ROWS,
    splits: Sequence[str] = SPLITS,
    epochs: int = 250,
    retrain: bool = False,
    on_done: Callable[[TrialSpec, dict[str, Any] | None], None] | None = None,
    jobs: int = 1,
    backend: str = "local",
    address: str | None = None,
    seeds: Sequence[int] | None = None,
    root: str | os.PathLike[str] | None = None,
    command: str | None = None,
    progress: bool = True,
) -> list[TrialSpec]:
    """Run every (row, split, seed) without a current card; resumable after any interruption.

    With ``crowdnav_geo.scaleout`` installed the trials go through its ``run_trials`` (local
    processes, ``jobs`` at a time, or Ray); without it, one after the other in this process.

    Rows that resample others run after every training run, and bring along the source rows'
    missing runs (a source row not in ``rows`` is never retrained, even with ``retrain``).

    Returns:
        The trials that were run.
    """
    missing = missing_sources(rows)  # trained only where they have no current run yet
    trials = [
        *pending_trials(table_trials(models_dir, missing, splits, epochs, seeds, root, command)),
        *pending_trials(
            table_trials(models_dir, rows, splits, epochs, seeds, root, command), retrain
        ),
    ]
    first = [t for t in trials if row_by_key(t.kwargs["row"]).resamples is None]
    then = [t for t in trials if row_by_key(t.kwargs["row"]).resamples is not None]
    for phase in (first, then):
        _run_trials(phase, on_done, jobs, backend, address, progress)
    return trials


def missing_sources(rows: Sequence[TableRow]) -> tuple[TableRow, ...]:
    """The rows that resampling rows in ``rows`` evaluate and ``rows`` lacks (no repeats)."""
    listed = {row.key for row in rows}
    sources = [row_by_key(r.resamples) for r in rows if r.resamples is not None]
    return tuple({row.key: row for row in sources if row.key not in listed}.values())


def _run_trials(
    trials: list[TrialSpec],
    on_done: Callable[[TrialSpec, dict[str, Any] | None], None] | None,
    jobs: int,
    backend: str,
    address: str | None,
    progress: bool,
) -> None:
    """Run ``trials`` through ``crowdnav_geo.scaleout`` if installed, else one by one here."""
    if not trials:
        return
    try:
        from crowdnav_geo.scaleout import Trial, run_trials
    except ImportError:
        for spec in trials:
            card = run_trial(**spec.kwargs, output_dir=spec.output_dir, progress=progress)
            if on_done is not None:
                on_done(spec, card)
        return
    by_key = {t.key: t for t in trials}

    def done(outcome: Any) -> None:
        if on_done is not None:
            on_done(by_key[outcome.key], outcome.result if outcome.status == "done" else None)

    run_trials(
        [Trial(t.key, t.func, t.kwargs, t.output_dir) for t in trials],
        backend=backend,  # type: ignore[arg-type]
        address=address,
        jobs=jobs,
        progress=progress,
        on_done=done,
    )


METRICS = ("ade", "fde", "ade_mean_forecast", "fde_mean_forecast")
NOT_RUN = "not run"


def _seed_numbers(card: dict[str, Any]) -> dict[str, Any]:
    test = card["metrics"]["test"]
    return {
        "ade": test["ade"]["mean"],
        "fde": test["fde"]["mean"],
        "ade_sampling_std": test["ade"]["std"],
        "fde_sampling_std": test["fde"]["std"],
        "ade_mean_forecast": test["ade_mean_forecast"],
        "fde_mean_forecast": test["fde_mean_forecast"],
        "nll": test["nll"],
        "best_val_loss": card.get("best_val_loss"),
        "best_epoch": card.get("best_epoch"),
        "epochs": card.get("epochs_run"),
        "train_seconds": card.get("train_seconds"),
        "step_correlation": test.get("step_correlation", 0.0),
    }


def _spread(values: Sequence[float]) -> dict[str, float | None]:
    mean = sum(values) / len(values)
    if len(values) < 2:
        return {"mean": mean, "std": None}
    var = sum((v - mean) ** 2 for v in values) / (len(values) - 1)
    return {"mean": mean, "std": var**0.5}


def split_summary(seeds: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Mean and sample std over training seeds, and the validation-selected seed's numbers.

    Args:
        seeds: seed label -> :func:`_seed_numbers` of that run.
    """
    summary: dict[str, Any] = {"runs": len(seeds), "seeds": seeds}
    for metric in METRICS:
        summary[metric] = _spread([v[metric] for v in seeds.values()])
    with_val = {k: v for k, v in seeds.items() if v["best_val_loss"] is not None}
    if with_val:
        chosen = min(with_val, key=lambda k: with_val[k]["best_val_loss"])
        summary["val_selected"] = {"seed": chosen, **{m: seeds[chosen][m] for m in METRICS}}
    return summary


def _average(values: dict[str, Pair]) -> Pair | None:
    if not all(s in values for s in SPLITS):
        return None
    return (
        sum(values[s][0] for s in SPLITS) / len(SPLITS),
        sum(values[s][1] for s in SPLITS) / len(SPLITS),
    )


def _split_average(per_split: dict[str, Any], outer: str, inner: str) -> float | None:
    """Mean over the 5 splits of ``per_split[split][outer][inner]``; None if one is missing."""
    values = [per_split.get(s, {}).get(outer, {}).get(inner) for s in SPLITS]
    if any(v is None for v in values):
        return None
    return sum(values) / len(SPLITS)


def collect_results(
    models_dir: str | os.PathLike[str], rows: Sequence[TableRow] = ROWS, epochs: int = 250
) -> dict[str, Any]:
    """Every row's current runs from the cards under ``models_dir``, per split and seed."""
    out_rows = []
    for row in rows:
        per_split: dict[str, Any] = {}
        for split in SPLITS:
            seeds: dict[str, dict[str, Any]] = {}
            for seed in row.seed_list:
                folder = run_dir(models_dir, split, row, seed)
                card = read_card(folder)
                if is_current(card, row, epochs, folder):
                    assert card is not None
                    seeds["deterministic" if seed is None else str(seed)] = _seed_numbers(card)
            if seeds:
                per_split[split] = split_summary(seeds)
        averages: dict[str, float | None] = {}
        for metric in METRICS:
            averages[metric] = _split_average(per_split, metric, "mean")
            averages[f"val_selected_{metric}"] = _split_average(per_split, "val_selected", metric)
        out_rows.append(
            {
                "row": row.name,
                "key": row.key,
                "trained": row.trained,
                "seeds_planned": len(row.seed_list) if row.trained else 0,
                "train_overrides": row.train_overrides,
                "resamples": row.resamples,
                "per_split": per_split,
                "average": averages,
                "paper": row.paper,
                "paper_average": PAPER_STATED_AVERAGE.get(row.key)
                or (_average(row.paper) if row.paper else None),
            }
        )
    return {
        "splits": list(SPLITS),
        "epochs": epochs,
        "graph_numerics": GRAPH_NUMERICS,
        "rows": out_rows,
        "reference_measured": REFERENCE_MEASURED,
        "reference_measured_average": _average(REFERENCE_MEASURED),
        "metric": (
            "best-of-20 ADE/FDE [m] (each run: mean over sampling seeds 0, 1, 2) and the mean "
            "forecast's ADE/FDE [m]; per split: mean and sample std over training seeds"
        ),
    }


def _cell(pair: Pair | None) -> str:
    return "-" if pair is None else f"{pair[0]:.2f}/{pair[1]:.2f}"


def _pm(spread: dict[str, float | None]) -> str:
    std = spread["std"]
    return f"{spread['mean']:.2f}" + ("" if std is None else f"±{std:.2f}")


def _spread_cell(summary: dict[str, Any] | None, ade: str, fde: str) -> str:
    if summary is None:
        return NOT_RUN
    return f"{_pm(summary[ade])} / {_pm(summary[fde])}"


def _avg_cell(average: dict[str, float | None], ade: str, fde: str) -> str:
    a, f = average[ade], average[fde]
    if a is None or f is None:
        return "-"
    return f"{a:.2f}/{f:.2f}"


def _runs_text(row: dict[str, Any]) -> str:
    if not row["trained"]:
        return "deterministic"
    counts = [row["per_split"].get(s, {}).get("runs", 0) for s in SPLITS]
    return f"{'/'.join(str(c) for c in counts)} of {row['seeds_planned']}"


def render_markdown(results: dict[str, Any]) -> str:
    """The markdown tables of :func:`collect_results`."""
    splits = " | ".join(s.upper() for s in SPLITS)
    lines = [
        "# Forecaster table (ETH/UCY leave-one-out, ADE/FDE in m)",
        "",
        "Every trained row runs over several training seeds (0, 1, ...; 250 epochs each) on the",
        "5 leave-one-out splits. A cell is the mean ± sample std over the training seeds run so",
        "far; each run's best-of-20 is itself the mean over sampling seeds 0, 1, 2.",
        f"`{NOT_RUN}` = no run with the exact graphs yet (runs made before the graphs were",
        "computed exactly are not shown). The runs column gives the seeds run per split",
        "(ETH/HOTEL/UNIV/ZARA1/ZARA2) of those planned. Paper rows are the paper's Table 1;",
        "the reference row is Social-STGCNN's shipped checkpoints measured on a 2-core CPU.",
        "Kernels are computed on displacements (the reference code's behaviour) unless the row",
        f"says positions. Graphs: {results['graph_numerics']}.",
        "Rows *sampled with step-correlated noise* evaluate the weights of the row they name:",
        "their best-of-20 samples correlate each step's noise with the previous step's (AR(1),",
        "the correlation fitted per run by maximum likelihood on the split's validation",
        "windows; per-seed values in the JSON), so their mean forecast is that row's. The paper",
        "and the reference draw every step independently: compare these rows with each other,",
        "not with the paper's cells.",
        "Regenerate: `crowdgeo forecast table` (see the README for the full recompute).",
        "",
        "## Best-of-20, mean ± std over training seeds",
        "",
        f"| method | {splits} | AVG | runs |",
        "|" + "---|" * (len(SPLITS) + 3),
        "| Social-STGCNN, reference checkpoints measured | "
        + " | ".join(_cell(REFERENCE_MEASURED[s]) for s in SPLITS)
        + f" | {_cell(_average(REFERENCE_MEASURED))} | - |",
    ]
    for row in results["rows"]:
        cells = " | ".join(_spread_cell(row["per_split"].get(s), "ade", "fde") for s in SPLITS)
        avg = _avg_cell(row["average"], "ade", "fde")
        lines.append(f"| {row['row']} (ours) | {cells} | {avg} | {_runs_text(row)} |")
        if row["paper"]:
            paper_cells = " | ".join(_cell(row["paper"][s]) for s in SPLITS)
            lines.append(
                f"| {row['row']} (paper) | {paper_cells} | {_cell(row['paper_average'])} | - |"
            )
    lines += [
        "",
        "## Best-of-20 of the validation-selected seed",
        "",
        "Per split, the training seed with the lowest validation loss (never the test set);",
        "its seed in brackets. A separate column from the mean over seeds, not mixed with it.",
        "",
        f"| method | {splits} | AVG |",
        "|" + "---|" * (len(SPLITS) + 2),
    ]
    for row in results["rows"]:
        if not row["trained"]:
            continue
        chosen_cells = []
        for split in SPLITS:
            chosen = row["per_split"].get(split, {}).get("val_selected")
            chosen_cells.append(
                NOT_RUN
                if chosen is None
                else f"{chosen['ade']:.2f}/{chosen['fde']:.2f} [{chosen['seed']}]"
            )
        avg = _avg_cell(row["average"], "val_selected_ade", "val_selected_fde")
        lines.append(f"| {row['row']} | {' | '.join(chosen_cells)} | {avg} |")
    lines += [
        "",
        "## Mean forecast (what a planner sees), mean ± std over training seeds",
        "",
        "The forecast's mean: the cumulative sum of the predicted per-step means from the last",
        "observed position; deterministic rows forecast only a mean. Rows sampled with",
        "step-correlated noise are left out: their mean forecast is the row they resample.",
        "",
        f"| method | {splits} | AVG | runs |",
        "|" + "---|" * (len(SPLITS) + 3),
    ]
    for row in results["rows"]:
        if row.get("resamples"):  # the same mean forecast as the row it resamples
            continue
        cells = " | ".join(
            _spread_cell(row["per_split"].get(s), "ade_mean_forecast", "fde_mean_forecast")
            for s in SPLITS
        )
        avg = _avg_cell(row["average"], "ade_mean_forecast", "fde_mean_forecast")
        lines.append(f"| {row['row']} | {cells} | {avg} | {_runs_text(row)} |")
    return "\n".join(lines) + "\n"


def render_table(
    models_dir: str | os.PathLike[str],
    out_md: str | os.PathLike[str],
    rows: Sequence[TableRow] = ROWS,
    epochs: int = 250,
) -> dict[str, Any]:
    """Write ``out_md`` and the JSON beside it (same stem); return the results."""
    results = collect_results(models_dir, rows, epochs)
    atomic_write_text(out_md, render_markdown(results))
    atomic_write_json(Path(out_md).with_suffix(".json"), results)
    return results
