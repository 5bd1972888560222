"""Evaluation speed: the univ test split (24,334 pedestrian-windows x 20 samples), deploy weights.

Target: <= 5 s; the reference takes 76 s (plus 297 s of preprocessing). Reports one
sampling seed (the target's definition) and the three seeds the table uses, plus window loading.
"""

from __future__ import annotations

import argparse
import time

import torch
from _forecast_common import write_results

from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.datasets import split_windows
from crowdnav_geo.forecast.evaluate import evaluate
from crowdnav_geo.scripting import output_folder, run_script, script_parser


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--scene", default="univ", help="test split evaluated")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    output_folder(args.out)
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    windows = split_windows(args.scene, "test")
    load_s = time.perf_counter() - start
    gnn = make_forecaster("gnn")
    evaluate(gnn, windows.subset(list(range(10))), seeds=(0,))  # warm up
    rows, data = [], {"scene": args.scene, "load_windows_s": load_s, "runs": []}
    for seeds in ((0,), (0, 1, 2)):
        start = time.perf_counter()
        metrics = evaluate(gnn, windows, num_samples=20, seeds=seeds)
        seconds = time.perf_counter() - start
        met = "yes" if seconds <= 5.0 else "NO"
        rows.append(
            [
                f"{args.scene} test, {len(seeds)} seed(s)",
                str(metrics["pedestrian_windows"]),
                f"{load_s:.2f}",
                f"{seconds:.2f}",
                "<= 5 (1 seed)",
                met if len(seeds) == 1 else "-",
                "76 (+297 preprocessing)",
            ]
        )
        data["runs"].append(
            {
                "seeds": list(seeds),
                "seconds": seconds,
                "pedestrian_windows": metrics["pedestrian_windows"],
                "ade": metrics["ade"],
                "fde": metrics["fde"],
            }
        )
    write_results(
        args.out,
        "forecast_eval_speed",
        "Forecaster evaluation speed (best-of-20, deploy weights)",
        [
            "run",
            "pedestrian-windows",
            "load windows [s]",
            "evaluate [s]",
            "target [s]",
            "met",
            "reference [s]",
        ],
        rows,
        data,
    )


if __name__ == "__main__":
    run_script(main)
