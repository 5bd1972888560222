"""Time building the windows of all 5 leave-one-out splits x 3 parts, with peak memory.

Side by side, in the same run, a per-window, per-pedestrian loop that follows the reference
preprocessing's structure (without its graph building) on the test parts, for a ratio. With the
forecaster installed it also times windows + graphs (Social-STGCNN's complete graph, inverse kernel
on displacements) for all 15 parts and for the eth training part, which the reference took 437 s
to preprocess.

    python benchmarks/data_windows.py [--root DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np

from crowdnav_geo.data import load_windows, read_trajectories, recording_path, split_recordings
from crowdnav_geo.data.recordings import SCENES, SPLIT_PARTS
from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser


def loop_windows(xy_rows: np.ndarray, seq_len: int = 20) -> int:
    """Count windows the reference way: one window, then one pedestrian, at a time."""
    frames = np.unique(xy_rows[:, 0])
    per_frame = [xy_rows[xy_rows[:, 0] == f] for f in frames]
    kept = 0
    for start in range(len(frames) - seq_len + 1):
        chunk = np.concatenate(per_frame[start : start + seq_len])
        full = 0
        for ped in np.unique(chunk[:, 1]):
            if (chunk[:, 1] == ped).sum() == seq_len:
                full += 1
        kept += full >= 2
    return kept


def build_all(root: str | None) -> dict[str, int]:
    return {
        f"{scene}/{part}": len(load_windows(scene, part, root))
        for scene in SCENES
        for part in SPLIT_PARTS
    }


def time_ours(root: str | None) -> tuple[float, float, dict[str, int]]:
    """Wall time of one pass (untraced), then peak traced memory of a second pass."""
    start = time.perf_counter()
    counts = build_all(root)
    seconds = time.perf_counter() - start
    tracemalloc.start()
    build_all(root)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return seconds, peak / 2**20, counts


def time_with_graphs(root: str | None) -> tuple[float, float]:
    """Seconds for windows + graphs of all 15 parts, and of the eth training part alone."""
    import torch

    from crowdnav_geo.forecast.batches import WindowTensors
    from crowdnav_geo.forecast.graphs import GraphConfig

    torch.set_num_threads(1)
    graph = GraphConfig()
    start = time.perf_counter()
    for scene in SCENES:
        for part in SPLIT_PARTS:
            WindowTensors.from_windows(load_windows(scene, part, root), graph)
    all_s = time.perf_counter() - start
    start = time.perf_counter()
    WindowTensors.from_windows(load_windows("eth", "train", root), graph)
    return all_s, time.perf_counter() - start


def time_loop(root: str | None) -> tuple[float, float]:
    """Loop baseline vs ours on the five test parts only (the loop is slow)."""
    files = [recording_path(r, p, root) for s in SCENES for r, p in split_recordings(s, "test")]
    start = time.perf_counter()
    for file in files:
        traj = read_trajectories(file)
        rows = np.column_stack([traj.frames, traj.peds, traj.xy])
        loop_windows(rows)
    loop_s = time.perf_counter() - start
    start = time.perf_counter()
    for scene in SCENES:
        load_windows(scene, "test", root)
    ours_s = time.perf_counter() - start
    return loop_s, ours_s


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument(
        "--root", default=None, help="ETH/UCY folder (default: $CROWDGEO_DATA, else the cache)"
    )
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out)
    seconds, peak_mib, counts = time_ours(args.root)
    rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # before torch loads
    loop_s, ours_test_s = time_loop(args.root)
    graphs_all_s, graphs_eth_s = time_with_graphs(args.root)
    result = {
        "all_15_parts_s": round(seconds, 3),
        "peak_traced_mib": round(peak_mib, 1),
        "max_rss_mib": round(rss_mib, 1),
        "target_s": 10.0,
        "test_parts_loop_s": round(loop_s, 3),
        "test_parts_ours_s": round(ours_test_s, 3),
        "loop_over_ours": round(loop_s / ours_test_s, 1),
        "reference_eth_train_with_graphs_s": 437,
        "all_15_parts_with_graphs_s": round(graphs_all_s, 3),
        "eth_train_with_graphs_s": round(graphs_eth_s, 3),
        "eth_train_reference_over_ours": round(437 / graphs_eth_s),
        "windows": counts,
    }
    table = "\n".join(
        [
            "| benchmark | ours | reference-style loop | ratio | target |",
            "|---|---|---|---|---|",
            f"| windows, all 5 splits x 3 parts | {seconds:.2f} s (peak {peak_mib:.0f} MiB "
            f"traced, {rss_mib:.0f} MiB RSS) | reference: 437 s for eth train alone, with graphs "
            f"| - | <= 10 s |",
            f"| windows, the 5 test parts | {ours_test_s:.2f} s | {loop_s:.2f} s "
            f"| {loop_s / ours_test_s:.0f}x | - |",
            f"| windows + graphs, all 15 parts | {graphs_all_s:.2f} s | - | - | - |",
            f"| windows + graphs, eth train | {graphs_eth_s:.2f} s | 437 s (reference) "
            f"| {437 / graphs_eth_s:.0f}x | - |",
        ]
    )
    print(table)
    result["command"] = command_line("benchmarks/data_windows.py")
    atomic_write_json(out / "data_windows.json", result)
    text = f"# Data windows benchmark\n\n{table}\n\nCommand: `{result['command']}`\n"
    atomic_write_text(out / "data_windows.md", text)
    print(f"wrote {out / 'data_windows.md'} and .json")


if __name__ == "__main__":
    run_script(main)
