"""``crowdgeo forecast train|evaluate|table|plot``: the forecaster from the command line.

Handlers import torch and the data only when they run, so ``crowdgeo --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast.correlated import check_step_correlation

SPLIT_CHOICES = ("eth", "hotel", "univ", "zara1", "zara2")


def add_parser(subparsers: Any) -> None:
    """Attach the ``forecast`` command group."""
    parser = subparsers.add_parser("forecast", help="train, evaluate and plot the GNN forecaster")
    commands = parser.add_subparsers(dest="forecast_command", metavar="COMMAND", required=True)

    train = commands.add_parser("train", help="train Social-STGCNN with a geometric graph")
    train.add_argument(
        "--scene",
        default="eth",
        choices=(*SPLIT_CHOICES, "all"),
        help="held-out test scene, or 'all' (train/ + val/ of all recordings)",
    )
    train.add_argument(
        "--source",
        default=None,
        help="train on the simulator's crowds instead of an ETH/UCY split: "
        "sim:<scenario>[+<scenario>...]:<behavior>:<first seed>-<last seed>, "
        "e.g. sim:circle_crossing+corridor:social_force:1000000-1000199",
    )
    train.add_argument(
        "--graph", default="complete", help="graph of the spatial edges (a graph registry name)"
    )
    train.add_argument("--kernel", default="inverse", help="edge weight kernel (registry name)")
    train.add_argument(
        "--kernel-on",
        default="displacements",
        choices=("displacements", "positions"),
        help="what the kernel's distances are computed on",
    )
    train.add_argument("--epochs", type=int, default=250, help="training epochs")
    train.add_argument("--seed", type=int, default=0, help="seed of weights and batch order")
    train.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    train.add_argument(
        "--batching",
        default="bucket",
        choices=("bucket", "random", "random_chunked"),
        help="bucket: windows of similar pedestrian counts together; random: shuffled (the "
        "reference's); random_chunked: shuffled, computed in chunks of similar counts",
    )
    train.add_argument("--rotate", action="store_true", help="random-rotation augmentation")
    train.add_argument(
        "--residual-cv",
        action="store_true",
        help="the loop variant: predict the residual from constant velocity",
    )
    train.add_argument(
        "--cv-fraction",
        type=float,
        default=1.0,
        help="with --residual-cv: the share of constant velocity the residual is added to, in "
        "(0, 1]",
    )
    train.add_argument(
        "--mean-ade-weight",
        type=float,
        default=0.0,
        help="weight of the mean-forecast ADE term added to the NLL [nats per m]",
    )
    train.add_argument("--config", default=None, help="JSON dict of TrainConfig overrides")
    train.add_argument("--out", required=True, help="run folder (weights.pt, card.json, last.pt)")
    train.add_argument("--tensorboard", default=None, help="TensorBoard log folder")
    train.add_argument("--no-evaluate", action="store_true", help="skip the test evaluation")
    train.add_argument("--no-progress", action="store_true", help="no per-epoch progress lines")
    train.add_argument("--json", action="store_true", help="print the card as JSON")
    train.set_defaults(func=_train)

    evaluate = commands.add_parser("evaluate", help="best-of-N ADE/FDE on a test split")
    evaluate.add_argument("--scene", default="eth", choices=SPLIT_CHOICES, help="split")
    evaluate.add_argument(
        "--part", default="test", choices=("train", "val", "test"), help="part of the split"
    )
    source = evaluate.add_mutually_exclusive_group()
    source.add_argument("--weights", default=None, help="weights.pt (ours) or a reference .pth")
    source.add_argument(
        "--forecaster", default=None, help="registry name (default gnn with the deploy weights)"
    )
    evaluate.add_argument("--samples", type=int, default=20, help="N of best-of-N")
    evaluate.add_argument(
        "--seeds", type=int, nargs="+", default=[0, 1, 2], help="sampling seeds, averaged"
    )
    evaluate.add_argument(
        "--step-correlation",
        type=_step_correlation,
        default=0.0,
        help="AR(1) correlation of the samples' consecutive steps in [-1, 1] (0: independent "
        "steps), or 'fit': its maximum-likelihood value on the split's validation windows",
    )
    evaluate.add_argument("--json", action="store_true", help="print JSON instead of text")
    evaluate.set_defaults(func=_evaluate)

    table = commands.add_parser(
        "table",
        help="train + evaluate the paper's table over training seeds (long; resumable)",
        description="Train and evaluate every (row, split, training seed) without a finished "
        "card under --models-dir, then render the table. Interrupted runs resume.",
    )
    table.add_argument("--rows", nargs="+", default=None, help="row keys (default: all)")
    table.add_argument(
        "--splits",
        nargs="+",
        default=list(SPLIT_CHOICES),
        choices=SPLIT_CHOICES,
        help="held-out splits to run",
    )
    table.add_argument("--epochs", type=int, default=250, help="training epochs per model")
    table.add_argument(
        "--seeds", type=int, nargs="+", default=None, help="only these training seeds"
    )
    table.add_argument(
        "--jobs", type=int, default=1, help="runs at a time (one core and one thread each)"
    )
    table.add_argument(
        "--backend", default="local", choices=("local", "ray"), help="where the runs execute"
    )
    table.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    table.add_argument(
        "--models-dir",
        default="models",
        help="one run folder per row, split and seed; finished runs are reused",
    )
    table.add_argument("--out", default="docs/results/forecast_table.md", help="markdown table")
    table.add_argument("--retrain", action="store_true", help="train again even finished runs")
    table.add_argument("--render-only", action="store_true", help="only rebuild the table")
    table.add_argument("--list", action="store_true", help="print the runs still to do, then stop")
    table.add_argument("--no-progress", action="store_true", help="no progress bars")
    table.add_argument("--json", action="store_true", help="print JSON instead of the table")
    table.set_defaults(func=_table)

    plot = commands.add_parser("plot", help="the paper's Figure 1 / Figure 3 as PNG")
    plot.add_argument(
        "--figure", type=int, choices=(1, 3), required=True, help="1: the graphs; 3: forecasts"
    )
    plot.add_argument("--out", required=True, help="PNG path")
    plot.add_argument("--scene", default="univ", choices=SPLIT_CHOICES, help="test split drawn")
    plot.add_argument(
        "--window",
        type=int,
        default=None,
        help="test window index (default: the first with 4-9 pedestrians, all moving)",
    )
    plot.add_argument("--weights", default=None, help="weights for Figure 3 (default: deploy)")
    plot.add_argument("--graph", default="fov", help="graph drawn in Figure 1")
    plot.add_argument("--seed", type=int, default=0, help="seed of the sampled futures")
    plot.set_defaults(func=_plot)


def _json_arg(option: str, text: str) -> Any:
    """``text`` parsed as JSON, else a :class:`ConfigError` naming ``option``."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError(f"{option}: not valid JSON ({error}): {text!r}") from error


def _print(payload: Any, as_json: bool, text: str) -> None:
    print(json.dumps(payload, indent=2, sort_keys=True) if as_json else text)


def _metrics_text(metrics: dict[str, Any]) -> str:
    nll = metrics["nll"]
    rho = metrics.get("step_correlation")
    sampler = "" if rho is None else f" (step correlation {rho:.3f})"
    return (
        f"best-of-{metrics['num_samples']}{sampler} ADE {metrics['ade']['mean']:.4f} "
        f"+- {metrics['ade']['std']:.4f}  FDE {metrics['fde']['mean']:.4f} "
        f"+- {metrics['fde']['std']:.4f}  | mean forecast ADE {metrics['ade_mean_forecast']:.4f} "
        f"FDE {metrics['fde_mean_forecast']:.4f} | NLL {'-' if nll is None else f'{nll:.4f}'} "
        f"| {metrics['pedestrian_windows']} pedestrian-windows"
    )


def _train(args: argparse.Namespace) -> int:
    from crowdnav_geo.config import apply_overrides
    from crowdnav_geo.forecast.cards import training_card, write_card
    from crowdnav_geo.forecast.datasets import split_windows
    from crowdnav_geo.forecast.evaluate import evaluate
    from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster
    from crowdnav_geo.forecast.graphs import GraphConfig
    from crowdnav_geo.forecast.network import NetworkConfig
    from crowdnav_geo.forecast.train import TrainConfig, train

    try:
        network = NetworkConfig(residual_cv=args.residual_cv, cv_fraction=args.cv_fraction)
    except ValueError as error:
        raise ConfigError(f"--cv-fraction: {error} (--residual-cv turns it on)") from error
    config = TrainConfig(
        scene=args.source or args.scene,
        epochs=args.epochs,
        seed=args.seed,
        num_threads=args.threads,
        batching=args.batching,
        rotation_augment=args.rotate,
        mean_ade_weight=args.mean_ade_weight,
        graph=GraphConfig(graph=args.graph, kernel=args.kernel, kernel_on=args.kernel_on),
        network=network,
    )
    if args.config:
        config = apply_overrides(config, _json_arg("--config", args.config), where="--config")
    train_windows = split_windows(config.scene, "train")
    val_windows = split_windows(config.scene, "val")
    result = train(
        config,
        train_windows,
        val_windows,
        out_dir=args.out,
        progress=not args.no_progress,
        tensorboard_dir=args.tensorboard,
    )
    metrics = {}
    if config.scene in SPLIT_CHOICES and not args.no_evaluate:
        forecaster = GNNForecaster.from_model(result.model, config.graph)
        metrics["test"] = evaluate(forecaster, split_windows(config.scene, "test"))
    card = training_card(
        config,
        result,
        f"{config.scene} train ({len(train_windows)} windows)",
        f"{config.scene} val ({len(val_windows)} windows)",
        args.command_line,
        metrics,
    )
    write_card(args.out, card)
    text = f"best val NLL {result.best_val_loss:.4f} at epoch {result.best_epoch}; "
    text += f"{card['train_seconds']:.1f} s; weights in {Path(args.out) / 'weights.pt'}"
    if "test" in metrics:
        text += "\n" + _metrics_text(metrics["test"])
    _print(card, args.json, text)
    return 0


def _step_correlation(text: str) -> float | str:
    """``--step-correlation``: ``fit`` or a number in [-1, 1]."""
    if text == "fit":
        return text
    try:
        return check_step_correlation(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 'fit' or a number in [-1, 1], got {text!r}"
        ) from None


def _evaluate(args: argparse.Namespace) -> int:
    import torch

    from crowdnav_geo.forecast.base import make_forecaster
    from crowdnav_geo.forecast.correlated import fit_step_correlation
    from crowdnav_geo.forecast.datasets import split_windows
    from crowdnav_geo.forecast.evaluate import collect_forecasts, evaluate, whitened_residuals

    torch.set_num_threads(1)
    if args.weights:
        forecaster = make_forecaster("gnn", checkpoint=args.weights)
    else:
        forecaster = make_forecaster(args.forecaster or "gnn")
    rho = args.step_correlation
    if rho == "fit":
        validation = collect_forecasts(forecaster, split_windows(args.scene, "val"))
        try:
            rho = fit_step_correlation(whitened_residuals(validation))
        except ValueError as error:  # a deterministic forecaster has nothing to correlate
            raise ConfigError(f"--step-correlation fit: {error}") from error
    windows = split_windows(args.scene, args.part)
    metrics = evaluate(forecaster, windows, args.samples, args.seeds, step_correlation=rho)
    metrics.update({"scene": args.scene, "part": args.part})
    _print(metrics, args.json, f"{args.scene} {args.part}: {_metrics_text(metrics)}")
    return 0


def _table(args: argparse.Namespace) -> int:
    from crowdnav_geo.forecast.table import (
        ROWS,
        pending_trials,
        render_table,
        row_by_key,
        run_table,
        table_trials,
    )

    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    try:
        rows = ROWS if args.rows is None else tuple(row_by_key(k) for k in args.rows)
    except KeyError as error:  # unknown row key: bad input, not a bug
        raise ConfigError(f"--rows: {error.args[0]}") from error

    if args.list:
        trials = table_trials(args.models_dir, rows, args.splits, args.epochs, args.seeds)
        for trial in pending_trials(trials, args.retrain, dry_run=True):
            print(trial.key)
        return 0

    def rerender(*_: Any) -> None:
        render_table(args.models_dir, args.out, epochs=args.epochs)

    if not args.render_only:
        run_table(
            args.models_dir,
            rows,
            args.splits,
            epochs=args.epochs,
            retrain=args.retrain,
            on_done=rerender,
            jobs=args.jobs,
            backend=args.backend,
            address=args.address,
            seeds=args.seeds,
            command=args.command_line,
            progress=not args.no_progress,
        )
    results = render_table(args.models_dir, args.out, epochs=args.epochs)
    _print(results, args.json, Path(args.out).read_text())
    return 0


def _plot(args: argparse.Namespace) -> int:
    from crowdnav_geo.forecast.plots import plot_figure1, plot_figure3

    if args.figure == 1:
        path = plot_figure1(args.out, scene=args.scene, window=args.window, graph=args.graph)
    else:
        path = plot_figure3(
            args.out, scene=args.scene, window=args.window, weights=args.weights, seed=args.seed
        )
    print(f"wrote {path}")
    return 0
