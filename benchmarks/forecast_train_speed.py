"""Training speed on the eth split (2,785 windows): seconds per epoch and the 250-epoch total.

Target: a full 250-epoch run <= 3 min; the reference takes 4.9-7.0 s per epoch
(35-42 min) plus 437 s of preprocessing. By default it times a few epochs per thread count and
projects 250 (under 2 minutes); ``--full`` runs all 250 epochs with 1 thread.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _forecast_common import write_results

from crowdnav_geo.forecast.batches import WindowTensors
from crowdnav_geo.forecast.datasets import split_windows
from crowdnav_geo.forecast.train import TrainConfig, train
from crowdnav_geo.scripting import output_folder, run_script, script_parser


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--scene", default="eth", help="split trained on")
    parser.add_argument("--epochs", type=int, default=12, help="timed epochs per thread count")
    parser.add_argument(
        "--threads",
        type=int,
        nargs="+",
        default=[1],
        help="thread counts to time (2 threads crawl when the CPU is shared)",
    )
    parser.add_argument("--full", action="store_true", help="run 250 epochs (1 thread)")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    output_folder(args.out)
    start = time.perf_counter()
    train_windows = split_windows(args.scene, "train")
    val_windows = split_windows(args.scene, "val")
    windows_s = time.perf_counter() - start
    start = time.perf_counter()
    WindowTensors.from_windows(train_windows, TrainConfig().graph)
    WindowTensors.from_windows(val_windows, TrainConfig().graph)
    graphs_s = time.perf_counter() - start
    rows, data = [], {"scene": args.scene, "windows_s": windows_s, "graphs_s": graphs_s, "runs": []}
    plans = [(1, 250)] if args.full else [(t, args.epochs) for t in args.threads]
    for threads, epochs in plans:
        result = train(
            TrainConfig(scene=args.scene, epochs=epochs, num_threads=threads),
            train_windows,
            val_windows,
            progress=False,
        )
        per_epoch = np.array([h["seconds"] for h in result.history])
        steady = float(np.median(per_epoch[1:] if len(per_epoch) > 1 else per_epoch))
        total = float(per_epoch.sum()) if epochs == 250 else steady * 250
        met = "yes" if total + windows_s + graphs_s <= 180 else "NO"
        rows.append(
            [
                str(threads),
                str(epochs),
                f"{steady:.3f}",
                f"{total:.0f}" + ("" if epochs == 250 else " (projected)"),
                f"{windows_s + graphs_s:.2f}",
                "<= 180",
                met,
                "2100-2520 + 437",
            ]
        )
        data["runs"].append(
            {
                "threads": threads,
                "epochs": epochs,
                "median_epoch_s": steady,
                "total_250_s": total,
                "projected": epochs != 250,
                "best_val_loss": result.best_val_loss,
            }
        )
    write_results(
        args.out,
        "forecast_train_speed",
        f"Forecaster training speed ({args.scene} split, 250 epochs, batch 128)",
        [
            "threads",
            "epochs timed",
            "s / epoch (train + val)",
            "250 epochs [s]",
            "preprocessing [s]",
            "target [s]",
            "met",
            "reference [s]",
        ],
        rows,
        data,
    )


if __name__ == "__main__":
    run_script(main)
