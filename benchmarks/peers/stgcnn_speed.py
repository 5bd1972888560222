"""Social-STGCNN's forward pass and graph building beside our whole ``predict`` call.

One scene of 10 pedestrians (``--peds``), 8 observed frames, CPU, one torch thread; repetitions
alternate ours and theirs and medians are reported:

- Social-STGCNN: ``social_stgcnn`` with its ``checkpoint/social-stgcnn-eth/val_best.pth`` weights,
  eval mode under ``torch.no_grad``: the bare forward pass on a prepared graph, and its
  ``seq_to_graph`` (per-pair Python loops and networkx's normalised Laplacian) plus the forward;
- ours: ``make_forecaster("gnn_paper").predict(history)``, the whole call from absolute positions
  (validation, numpy graph, BatchNorm-folded network, post-processing to a ``Forecast``), and its
  parts.

Needs the Social-STGCNN checkout (``STGCNN_ROOT`` or ``--peers``) and ``networkx < 3`` (its
``from_numpy_matrix``). Run: ``python benchmarks/peers/stgcnn_speed.py --out docs/results``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from _peers import (
    DEFAULT_PEERS,
    add_to_path,
    load_line,
    markdown_table,
    paired_ratios,
    peer_root,
    write_results,
)

from crowdnav_geo.forecast import available_forecasters, make_forecaster
from crowdnav_geo.forecast.graphs_numpy import complete_inverse_graphs
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

#: This script, as the results quote it.
SCRIPT = "benchmarks/peers/stgcnn_speed.py"


def scene(peds: int, seed: int = 0) -> np.ndarray:
    """float32 [8, peds, 2] absolute positions [m] of walkers 0.4 s apart."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(-5, 5, (1, peds, 2))
    return (start + np.cumsum(rng.normal(0.3, 0.1, (8, peds, 2)), axis=0)).astype(np.float32)


def one_call_us(fn: Callable[[], Any], calls: int) -> float:
    """Mean time of one call [us] over ``calls`` calls."""
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return 1e6 * (time.perf_counter() - start) / calls


def build_parser() -> Any:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--peers", type=Path, default=DEFAULT_PEERS, help="folder of checkouts")
    parser.add_argument("--peds", type=int, default=10, help="pedestrians in the scene")
    parser.add_argument("--calls", type=int, default=300, help="calls per repetition")
    parser.add_argument("--repeats", type=int, default=15, help="alternating repetitions")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out)
    root = peer_root("stgcnn", args.peers)
    torch.set_num_threads(1)
    add_to_path(root)
    previous = os.getcwd()
    os.chdir(root)  # their modules expect to run from the checkout
    try:
        from model import social_stgcnn  # type: ignore[import-not-found]
        from utils import seq_to_graph  # type: ignore[import-not-found]
    finally:
        os.chdir(previous)
    model = social_stgcnn(
        n_stgcnn=1, n_txpcnn=5, output_feat=5, seq_len=8, kernel_size=3, pred_seq_len=12
    )
    weights = root / "checkpoint" / "social-stgcnn-eth" / "val_best.pth"
    model.load_state_dict(torch.load(weights, map_location="cpu", weights_only=True))
    model.eval()

    history = scene(args.peds)  # [8, N, 2]
    seq = history.transpose(1, 2, 0)[None].astype(np.float64)  # [1, N, 2, 8] as their loader
    seq_rel = np.zeros_like(seq)
    seq_rel[..., 1:] = seq[..., 1:] - seq[..., :-1]
    nodes, graph = seq_to_graph(torch.from_numpy(seq), torch.from_numpy(seq_rel), True)
    v_in = nodes[None].permute(0, 3, 1, 2).contiguous()  # [1, 2, 8, N]

    def their_forward() -> Any:
        with torch.no_grad():
            return model(v_in, graph)

    def their_graph_and_forward() -> Any:
        v, a = seq_to_graph(torch.from_numpy(seq), torch.from_numpy(seq_rel), True)
        with torch.no_grad():
            return model(v[None].permute(0, 3, 1, 2), a)

    name = "gnn_paper" if "gnn_paper" in available_forecasters() else "gnn"
    ours = make_forecaster(name)
    batched = history[None]
    mask = np.ones((1, args.peds), dtype=bool)
    steps = np.zeros_like(batched)
    steps[:, 1:] = batched[:, 1:] - batched[:, :-1]
    our_nodes = torch.from_numpy(steps).permute(0, 3, 1, 2)
    our_graph = torch.from_numpy(complete_inverse_graphs(batched, None))
    fused = ours.fused_model()  # type: ignore[attr-defined]
    compiled = ours.compiled_model()  # type: ignore[attr-defined]

    def our_torch_network() -> Any:
        with torch.inference_mode():
            return fused(our_nodes, our_graph, None)

    def our_compiled_network() -> Any:
        return compiled(steps, our_graph.numpy(), mask)

    cases: dict[str, Callable[[], Any]] = {
        "Social-STGCNN forward (graph given)": their_forward,
        "ours: whole predict call": lambda: ours.predict(history),
        "Social-STGCNN seq_to_graph + forward": their_graph_and_forward,
        "ours: torch network alone (BatchNorms folded)": our_torch_network,
        "ours: numpy graph alone": lambda: complete_inverse_graphs(batched, mask),
    }
    if compiled is not None:  # what predict runs where numba is installed
        cases["ours: compiled network alone"] = our_compiled_network
    calls = {k: max(10, args.calls // 20) if "seq_to_graph" in k else args.calls for k in cases}
    for fn in cases.values():
        one_call_us(fn, 5)  # warm-up
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.repeats):
        for key, fn in cases.items():
            times[key].append(one_call_us(fn, calls[key]))
    medians = {k: float(np.median(v)) for k, v in times.items()}
    load = load_line().split("load average:")[-1].strip()
    their_forward_key = "Social-STGCNN forward (graph given)"
    forward = medians[their_forward_key]
    full = medians["Social-STGCNN seq_to_graph + forward"]
    whole = medians["ours: whole predict call"]
    rows = [
        [key, f"{medians[key]:,.1f}", f"{min(v):,.1f}-{max(v):,.1f}", load]
        for key, v in times.items()
    ]
    paired = paired_ratios(times["ours: whole predict call"], times[their_forward_key])
    ratios = [
        ["our whole call / their bare forward", f"{whole / forward:.2f}x", "target <= 1.0x"],
        [
            "the same, median of the per-repetition ratios (range)",
            f"{np.median(paired):.2f}x ({min(paired):.2f}-{max(paired):.2f})",
            "target <= 1.0x",
        ],
        ["their seq_to_graph + forward / our whole call", f"{full / whole:.1f}x", "target >= 40x"],
    ]
    table = (
        markdown_table(["case", "median [us]", "range [us]", "load (1, 5, 15 min)"], rows)
        + "\n\n"
        + markdown_table(["ratio", "measured", "target"], ratios)
    )
    print(table)
    preamble = (
        f"`{command_line(SCRIPT)}`: one scene of {args.peds} pedestrians, CPU, 1 torch thread, "
        f"{args.repeats} alternating repetitions (medians; range beside). Theirs: the eth "
        "checkpoint, eval mode, `torch.no_grad`; `seq_to_graph` with its per-pair loops and "
        f"networkx. Ours: `{name}`, the whole `predict` call from absolute positions to a "
        "`Forecast` (input checks, float64 graph, network, post-processing); its network is the "
        "compiled one where numba is installed."
    )
    write_results(
        out,
        "peers_stgcnn",
        "Social-STGCNN beside our forecaster",
        preamble,
        table,
        {
            "benchmark": "peers_stgcnn",
            "command": command_line(SCRIPT),
            "peds": args.peds,
            "times_us": times,
            "medians_us": medians,
            "paired_ratio_whole_over_forward": paired,
        },
    )


if __name__ == "__main__":
    run_script(main)
