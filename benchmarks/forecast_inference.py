"""Forecaster latency: one 10-pedestrian scene and 64 scenes in one call (graph included).

Targets: <= 1 ms single scene, <= 5 ms for 64 scenes; the reference takes 14 ms for the
graph plus 0.3 ms for the forward pass of one scene (timed beside ours by
``benchmarks/peers/stgcnn_speed.py``). Columns: the whole ``predict`` call, and the parts it is
made of (the graph it builds, the network it runs: the compiled one where numba is installed, for
calls of up to ``compiled_max_slots`` scenes x pedestrians), and the BatchNorm-folded torch network
beside it. Runs in a few seconds; ``uptime``'s
load is printed beside each row.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from _forecast_common import timed, write_results
from _machine import uptime_load

from crowdnav_geo.forecast import available_forecasters, make_forecaster
from crowdnav_geo.forecast.graphs import build_graphs, step_displacements
from crowdnav_geo.forecast.graphs_numpy import complete_inverse_graphs, numpy_graph_supported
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
    names = ("gnn_paper", "gnn") if "gnn_paper" in available_forecasters() else ("gnn",)
    rows, data = [], {"threads": args.threads, "repeats": args.repeats, "cases": []}
    sizes = [(1, 10, 1.0, 14.3), (64, 10, 5.0, None), (16, 20, None, None)]
    for name in names:
        gnn = make_forecaster(name)
        fused = gnn.fused_model()  # type: ignore[attr-defined]
        compiled = gnn.compiled_model()  # type: ignore[attr-defined]
        for batch, peds, target, reference in sizes:
            history = scenes(batch, peds)
            single = history[0] if batch == 1 else history
            full = timed(lambda single=single, f=gnn: f.predict(single), args.repeats) * 1e3
            tensor = torch.from_numpy(history)
            mask = torch.ones(batch, peds, dtype=torch.bool)
            if numpy_graph_supported(gnn.graph):  # type: ignore[attr-defined]
                on = gnn.graph.kernel_on  # type: ignore[attr-defined]
                graph_ms = (
                    timed(
                        lambda h=history, on=on: complete_inverse_graphs(h, None, on), args.repeats
                    )
                    * 1e3
                )
            else:
                graph_ms = (
                    timed(lambda t=tensor, m=mask, g=gnn.graph: build_graphs(t, m, g), args.repeats)
                    * 1e3
                )  # type: ignore[attr-defined]
            with torch.inference_mode():
                nodes = step_displacements(tensor).permute(0, 3, 1, 2)
                adjacency = build_graphs(tensor, mask, gnn.graph)  # type: ignore[attr-defined]
                torch_ms = (
                    timed(lambda n=nodes, a=adjacency, f=fused: f(n, a, None), args.repeats) * 1e3
                )
            if not gnn.uses_compiled_network(batch * peds):  # type: ignore[attr-defined]
                net_ms = torch_ms
            else:
                arrays = (step_displacements(tensor).numpy(), adjacency.numpy(), mask.numpy())
                net_ms = timed(lambda a=arrays, c=compiled: c(*a), args.repeats) * 1e3
            median = float(np.median(full))
            met = "-" if target is None else ("yes" if median <= target else "NO")
            label = f"{name}, {batch} scene{'s' if batch > 1 else ''} x {peds} peds"
            rows.append(
                [
                    label,
                    f"{median:.3f}",
                    f"{np.percentile(full, 90):.3f}",
                    f"{np.median(graph_ms):.3f}",
                    f"{np.median(net_ms):.3f}",
                    f"{np.median(torch_ms):.3f}",
                    "-" if target is None else f"<= {target}",
                    met,
                    "-" if reference is None else f"{reference} (14 graph + 0.3 forward)",
                    uptime_load(),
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
                    "network_ms_median": float(np.median(net_ms)),
                    "network": "torch" if net_ms is torch_ms else "compiled",
                    "torch_network_ms_median": float(np.median(torch_ms)),
                    "target_ms": target,
                    "reference_ms": reference,
                    "uptime_load": rows[-1][-1],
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
                "-",
                uptime_load(),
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
            "its graph [ms]",
            "its network [ms]",
            "torch network [ms]",
            "target [ms]",
            "met",
            "reference [ms]",
            "load (1, 5, 15 min)",
        ],
        rows,
        data,
    )


if __name__ == "__main__":
    run_script(main)
