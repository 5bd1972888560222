"""Forecaster latency: one 10-pedestrian scene and 64 scenes in one call (graph included).

Targets: <= 1 ms single scene, <= 5 ms for 64 scenes; the reference takes 14 ms for the
graph plus 0.3 ms for the forward pass of one scene. Runs in a few seconds.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from _forecast_common import timed, write_results

from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.gnn_forecaster import predict_steps
from crowdnav_geo.forecast.graphs import build_graphs
from crowdnav_geo.scripting import output_folder, run_script, script_parser


def scenes(batch: int, peds: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    start = rng.uniform(-5, 5, (batch, 1, peds, 2))
    return (start + np.cumsum(rng.normal(0.3, 0.1, (batch, 8, peds, 2)), axis=1)).astype(np.float32)


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--repeats", type=int, default=500, help="timed calls per case")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    output_folder(args.out)
    torch.set_num_threads(args.threads)
    gnn = make_forecaster("gnn")
    rows, data = [], {"threads": args.threads, "repeats": args.repeats, "cases": []}
    cases = [
        ("gnn, 1 scene x 10 peds", 1, 10, 1.0, 14.3),
        ("gnn, 64 scenes x 10 peds", 64, 10, 5.0, None),
        ("gnn, 16 scenes x 20 peds", 16, 20, None, None),
    ]
    for label, batch, peds, target, reference in cases:
        history = scenes(batch, peds)
        single = history[0] if batch == 1 else history
        full = timed(lambda single=single: gnn.predict(single), args.repeats) * 1e3
        tensor = torch.from_numpy(history)
        mask = torch.ones(batch, peds, dtype=torch.bool)
        with torch.inference_mode():
            graph_ms = (
                timed(lambda t=tensor, m=mask: build_graphs(t, m, gnn.graph), args.repeats) * 1e3
            )
            net_ms = (
                timed(
                    lambda t=tensor, m=mask: predict_steps(gnn.model, gnn.graph, t, m), args.repeats
                )
                * 1e3
            )
        median = float(np.median(full))
        met = "-" if target is None else ("yes" if median <= target else "NO")
        rows.append(
            [
                label,
                f"{median:.3f}",
                f"{np.percentile(full, 90):.3f}",
                f"{np.median(graph_ms):.3f}",
                f"{np.median(net_ms):.3f}",
                "-" if target is None else f"<= {target}",
                met,
                "-" if reference is None else f"{reference} (14 graph + 0.3 forward)",
            ]
        )
        data["cases"].append(
            {
                "case": label,
                "batch": batch,
                "peds": peds,
                "predict_ms_median": median,
                "predict_ms_p90": float(np.percentile(full, 90)),
                "graph_ms_median": float(np.median(graph_ms)),
                "graph_plus_network_ms_median": float(np.median(net_ms)),
                "target_ms": target,
                "reference_ms": reference,
            }
        )
    for name in ("constant_velocity", "linear"):
        forecaster = make_forecaster(name)
        history = scenes(64, 10)
        ms = timed(lambda f=forecaster, h=history: f.predict(h), args.repeats) * 1e3
        rows.append(
            [
                f"{name}, 64 scenes x 10 peds",
                f"{np.median(ms):.3f}",
                f"{np.percentile(ms, 90):.3f}",
                "-",
                "-",
                "-",
                "-",
                "-",
            ]
        )
        data["cases"].append({"case": f"{name} 64x10", "predict_ms_median": float(np.median(ms))})
    write_results(
        args.out,
        "forecast_inference",
        f"Forecaster inference latency (CPU, torch threads = {args.threads})",
        [
            "case",
            "predict median [ms]",
            "p90 [ms]",
            "graph only [ms]",
            "graph + network [ms]",
            "target [ms]",
            "met",
            "reference [ms]",
        ],
        rows,
        data,
    )


if __name__ == "__main__":
    run_script(main)
