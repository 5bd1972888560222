"""Social-STGCNN's own training script, run on the CPU with a seed, evaluated by our evaluator.

Does the reference's *training procedure* reach its shipped checkpoints' test errors, or were
those checkpoints favourable draws? This script runs the reference's ``train.py`` unchanged in
what it computes, from a checkout you make yourself, with five edits to a copy written into
``--work`` (nothing of theirs is stored in this repository):

- ``.cuda()`` removed (CPU), the validation loader's worker process removed (``num_workers=0``);
- ``torch.manual_seed``, ``numpy.random.seed`` and ``random.seed`` set from ``--seed`` (the
  reference sets none), and one torch thread;
- its per-window graph builder ``seq_to_graph`` (per-pair Python loops and networkx's normalised
  Laplacian, about 15 minutes of preprocessing per recording here) swapped for a vectorised
  numpy one written here that gives the same float32 tensors bit for bit: float32 displacement
  differences, their float64 inverse norms (0 where equal), self-loops of 1, then
  ``I - D^-1/2 A D^-1/2``. The script checks the two are identical on random windows (repeated
  displacements included) before any run;
- its per-batch log lines silenced and the epoch line timed.

The best-validation weights (``val_best.pth``) are then evaluated as ``crowdgeo forecast
evaluate`` does (best-of-20 ADE/FDE over sampling seeds 0-2, the mean forecast, the test NLL)
with the validation loss our training selects by, beside the shipped checkpoints.

Each run is resumable at the run level: a ``(scene, seed)`` whose ``result.json`` exists in
``--work`` is not run again. Runs go ``--jobs`` at a time (one core each). About 30 minutes per
250-epoch run on one core of the 2-core machine.

Needs the Social-STGCNN checkout (``STGCNN_ROOT`` or ``--peers``) and a Python with its
requirements (``networkx < 3``, see ``README.md`` here) and this package. Run:
``python benchmarks/peers/stgcnn_train.py --scenes zara1 zara2 --seeds 0 1 --out docs/results``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import torch
from _peers import DEFAULT_PEERS, add_to_path, load_line, markdown_table, peer_root, write_results

from crowdnav_geo.data.windows import load_windows
from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.batches import WindowTensors
from crowdnav_geo.forecast.checkpoint import read_weights
from crowdnav_geo.forecast.evaluate import evaluate
from crowdnav_geo.forecast.train import validation_loss
from crowdnav_geo.io import atomic_write_json
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

SCRIPT = "benchmarks/peers/stgcnn_train.py"
SCENES = ("eth", "hotel", "univ", "zara1", "zara2")

#: The vectorised graph builder put in place of the reference's ``seq_to_graph``.
FAST_GRAPHS = """
import utils as _ref_utils
def _fast_seq_to_graph(seq_, seq_rel, norm_lap_matr=True):
    # the reference's seq_to_graph: float32 differences, float64 kernel and Laplacian
    rel = seq_rel.squeeze().numpy() if hasattr(seq_rel, "numpy") else np.asarray(seq_rel).squeeze()
    if rel.ndim == 2:
        rel = rel[None]
    rel = rel.astype(np.float32)  # [N, 2, T]
    n, _, t = rel.shape
    V = np.transpose(rel, (2, 0, 1)).astype(np.float64)  # [T, N, 2]
    dx = rel[:, None, 0, :] - rel[None, :, 0, :]  # [N, N, T] float32
    dy = rel[:, None, 1, :] - rel[None, :, 1, :]
    n2 = (dx * dx + dy * dy).astype(np.float64)
    norm = np.sqrt(n2)
    with np.errstate(divide="ignore"):
        k = np.where(norm == 0, 0.0, 1.0 / norm)
    A = np.transpose(k, (2, 0, 1)).copy()  # [T, N, N]
    idx = np.arange(n)
    A[:, idx, idx] = 1.0
    if norm_lap_matr:
        deg = A.sum(axis=2)  # [T, N]
        inv = 1.0 / np.sqrt(deg)
        L = -A * inv[:, :, None] * inv[:, None, :]
        L[:, idx, idx] += 1.0
        A = L
    return torch.from_numpy(V).type(torch.float), torch.from_numpy(A).type(torch.float)
_ref_utils.seq_to_graph = _fast_seq_to_graph
seq_to_graph = _fast_seq_to_graph
"""

#: (text in the reference's train.py, its replacement); every one must be found.
EDITS = (
    (".cuda()", ""),
    ("num_workers=1)", "num_workers=0)"),
    (
        "args = parser.parse_args()",
        "parser.add_argument('--seed', type=int, default=0)\n"
        "args = parser.parse_args()\ntorch.set_num_threads(1)\ntorch.manual_seed(args.seed)\n"
        "np.random.seed(args.seed)\nimport random; random.seed(args.seed)\n"
        "import time as _t; _t0=_t.time()",
    ),
    ("print('TRAIN:','\\t Epoch:', epoch,'\\t Loss:',loss_batch/batch_count)", "pass"),
    ("print('VALD:','\\t Epoch:', epoch,'\\t Loss:',loss_batch/batch_count)", "pass"),
    (
        "print('Epoch:',args.tag,\":\", epoch)",
        "print('Epoch:',args.tag,':', epoch, 'elapsed', round(_t.time()-_t0,1), flush=True)",
    ),
)


def patched_train_script(root: Path) -> str:
    """The reference's ``train.py`` with :data:`EDITS` and :data:`FAST_GRAPHS` applied.

    Raises:
        ConfigError: A text to edit is not in the checkout's ``train.py`` (another commit).
    """
    text = (root / "train.py").read_text()
    for old, new in EDITS:
        if old not in text:
            raise ConfigError(f"{root / 'train.py'} has no {old!r}: not the commit measured")
        text = text.replace(old, new)
    if "#Data prep" not in text:
        raise ConfigError(f"{root / 'train.py'} has no '#Data prep' line: not the commit measured")
    return text.replace("#Data prep", FAST_GRAPHS + "\n#Data prep", 1)


def check_fast_graphs(root: Path, trials: int = 200) -> None:
    """Raise unless the vectorised builder equals the reference's on random windows, bit for bit."""
    add_to_path(root)
    import utils  # the reference's module (networkx < 3)

    namespace: dict[str, Any] = {"np": np, "torch": torch}
    exec(FAST_GRAPHS.replace("_ref_utils.seq_to_graph = _fast_seq_to_graph", ""), namespace)
    fast = namespace["_fast_seq_to_graph"]
    rng = np.random.default_rng(0)
    for trial in range(trials):
        peds = int(rng.integers(2, 12))
        positions = np.round(rng.normal(0.0, 3.0, (peds, 2, 8)), 2)
        rel = np.zeros_like(positions)
        rel[:, :, 1:] = np.diff(positions, axis=2)
        if trial % 3 == 0:
            rel[1] = rel[0]  # equal displacements: weight 0 in the reference
        args = (torch.from_numpy(positions).float()[None], torch.from_numpy(rel).float()[None])
        for theirs, ours in zip(utils.seq_to_graph(*args), fast(*args), strict=True):
            if not torch.equal(theirs, ours):
                raise RuntimeError(f"the vectorised graph builder differs on trial {trial}")


def evaluate_weights(weights: Path, scene: str) -> dict[str, Any]:
    """What ``crowdgeo forecast evaluate --weights`` gives on the test part, and the val loss.

    ``val_loss`` is the objective our training selects weights by (the mean over validation
    windows of each window's mean NLL, ``train.validation_loss``), so it compares with the
    ``best_val_loss`` of our runs' cards.
    """
    torch.set_num_threads(1)
    forecaster = make_forecaster("gnn", checkpoint=weights)
    test = evaluate(forecaster, load_windows(scene, "test"))
    model, graph = read_weights(weights)
    val = WindowTensors.from_windows(load_windows(scene, "val"), graph)
    return {"test": test, "val_loss": validation_loss(model, val, batch_size=128)}


def train_one(root: Path, work: Path, scene: str, seed: int, epochs: int) -> dict[str, Any]:
    """Train (unless its ``result.json`` exists), evaluate and return one run's result."""
    run = work / f"{scene}-s{seed}"
    result_path = run / "result.json"
    if result_path.exists():
        result: dict[str, Any] = json.loads(result_path.read_text())
        return result
    run.mkdir(parents=True, exist_ok=True)
    for name in ("model.py", "utils.py", "metrics.py", "datasets"):
        link = run / name
        if not link.exists():
            link.symlink_to(root / name)
    (run / "train_cpu.py").write_text(patched_train_script(root))
    tag = f"ref-{scene}-s{seed}"
    log_path = run / "train.log"
    if len(_epoch_lines(log_path, tag)) != epochs:  # unfinished: train from the start
        command = [sys.executable, "train_cpu.py", "--lr", "0.01", "--n_stgcnn", "1"]
        command += ["--n_txpcnn", "5", "--dataset", scene, "--tag", tag, "--use_lrschd"]
        command += ["--num_epochs", str(epochs), "--seed", str(seed)]
        with open(log_path, "w") as log:
            subprocess.run(command, cwd=run, stdout=log, stderr=subprocess.STDOUT, check=True)
    weights = run / "checkpoint" / tag / "val_best.pth"
    best = [line for line in log_path.read_text().splitlines() if "min_val_epoch" in line]
    result = {
        "scene": scene,
        "seed": seed,
        "epochs": epochs,
        "train_seconds": float(_epoch_lines(log_path, tag)[-1].split("elapsed")[1]),
        "best_epoch": int(best[-1].split("'min_val_epoch':")[1].split(",")[0]),
        **evaluate_weights(weights, scene),
    }
    atomic_write_json(result_path, result)
    return result


def _epoch_lines(log: Path, tag: str) -> list[str]:
    """The patched script's line for each finished epoch (``Epoch: <tag> : k elapsed s``)."""
    if not log.exists():
        return []
    return [line for line in log.read_text().splitlines() if line.startswith(f"Epoch: {tag} :")]


def _cell(metrics: dict[str, Any]) -> str:
    return f"{metrics['ade']['mean']:.3f}/{metrics['fde']['mean']:.3f}"


def _mean_cell(metrics: dict[str, Any]) -> str:
    return f"{metrics['ade_mean_forecast']:.3f}/{metrics['fde_mean_forecast']:.3f}"


def finished_runs(work: Path) -> list[dict[str, Any]]:
    """Every run in ``work`` with a ``result.json``, by split and seed."""
    results = [json.loads(p.read_text()) for p in work.glob("*-s*/result.json")]
    return sorted(results, key=lambda r: (SCENES.index(r["scene"]), r["seed"]))


def our_seeds(table: Path, scene: str) -> list[dict[str, Any]]:
    """Per-seed results of our Social-STGCNN row (``complete-inverse``) in ``table``, if any."""
    if not table.exists():
        return []
    rows = json.loads(table.read_text())["rows"]
    row = next((r for r in rows if r["key"] == "complete-inverse"), None)
    if row is None or scene not in row["per_split"]:
        return []
    return list(row["per_split"][scene]["seeds"].values())


def _range(values: list[float]) -> str:
    return f"{np.mean(values):.3f} ({min(values):.3f} to {max(values):.3f})"


def report_rows(
    results: list[dict[str, Any]], shipped: dict[str, dict[str, Any]], table: Path
) -> list[list[str]]:
    """The table: each run, then per split the runs' mean, ours and the shipped checkpoint.

    Columns: split, weights, best-of-20 ADE/FDE, mean-forecast ADE/FDE, validation loss, best
    epoch, training minutes.
    """
    rows = []
    for scene in [s for s in SCENES if s in shipped]:
        runs = [r for r in results if r["scene"] == scene]
        for r in runs:
            minutes = f"{r['train_seconds'] / 60:.0f}"
            rows.append([scene, f"reference code, seed {r['seed']}", _cell(r["test"])])
            rows[-1] += [_mean_cell(r["test"]), f"{r['val_loss']:.3f}", str(r["best_epoch"])]
            rows[-1].append(minutes)
        if len(runs) > 1:
            ade = _range([r["test"]["ade"]["mean"] for r in runs])
            fde = _range([r["test"]["fde"]["mean"] for r in runs])
            val = _range([r["val_loss"] for r in runs])
            name = f"reference code, mean ({len(runs)} seeds)"
            rows.append([scene, name, f"{ade} / {fde}", "-", val, "-", "-"])
        ours = our_seeds(table, scene)
        if ours:
            ade = _range([o["ade"] for o in ours])
            fde = _range([o["fde"] for o in ours])
            val = _range([o["best_val_loss"] for o in ours])
            mean = f"{np.mean([o['ade_mean_forecast'] for o in ours]):.3f}/"
            mean += f"{np.mean([o['fde_mean_forecast'] for o in ours]):.3f}"
            name = f"ours, Social-STGCNN row, mean ({len(ours)} seeds)"
            rows.append([scene, name, f"{ade} / {fde}", mean, val, "-", "-"])
        metrics = shipped[scene]
        rows.append([scene, "shipped checkpoint", _cell(metrics["test"])])
        rows[-1] += [_mean_cell(metrics["test"]), f"{metrics['val_loss']:.3f}", "-", "-"]
    for seed in sorted({r["seed"] for r in results}):
        runs = [r for r in results if r["seed"] == seed]
        if {r["scene"] for r in runs} == set(SCENES):
            ade = np.mean([r["test"]["ade"]["mean"] for r in runs])
            fde = np.mean([r["test"]["fde"]["mean"] for r in runs])
            name = f"reference code, seed {seed}"
            rows.append(["average", name, f"{ade:.3f}/{fde:.3f}", "-", "-", "-", "-"])
    return rows


def main() -> None:
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--peers", type=Path, default=DEFAULT_PEERS, help="folder of checkouts")
    parser.add_argument("--work", type=Path, default=Path("/tmp/stgcnn_train"), help="run folders")
    parser.add_argument(
        "--scenes", nargs="+", default=["zara1", "zara2"], choices=SCENES, help="test splits"
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds")
    parser.add_argument("--epochs", type=int, default=250, help="epochs per run")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time, one core each")
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="train nothing: tabulate the finished runs in --work",
    )
    args = parser.parse_args()
    out = output_folder(args.out)
    root = peer_root("stgcnn", args.peers)
    if not args.report_only:
        check_fast_graphs(root)
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        runs = [(scene, seed) for scene in args.scenes for seed in args.seeds]
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            futures = [
                pool.submit(train_one, root, args.work, scene, seed, args.epochs)
                for scene, seed in runs
            ]
            for future in futures:
                future.result()
    results = finished_runs(args.work)
    if not results:
        raise ConfigError(f"no finished run in {args.work}")
    scenes = sorted({r["scene"] for r in results}, key=SCENES.index)
    shipped = {
        scene: evaluate_weights(
            root / "checkpoint" / f"social-stgcnn-{scene}" / "val_best.pth", scene
        )
        for scene in scenes
    }
    table = Path(__file__).resolve().parents[2] / "docs" / "results" / "forecast_table.json"
    header = ["split", "weights", "test best-of-20 ADE/FDE [m]", "mean forecast ADE/FDE [m]"]
    header += ["validation loss [nats]", "best epoch", "train [min]"]
    preamble = (
        f"`{command_line(SCRIPT)}`: the reference's `train.py` (CPU, seeded, one thread, its graph "
        f"builder vectorised bit for bit) for {args.epochs} epochs; its best-validation weights "
        "evaluated as `crowdgeo forecast evaluate` does (best-of-20 over sampling seeds 0-2, and "
        "the mean forecast), beside its shipped checkpoints and our Social-STGCNN row (mean and "
        "range over training seeds, from `forecast_table.json`). Validation loss: the mean over "
        "validation windows of each window's mean NLL, the objective both select weights by. "
        f"Load at the end: {load_line().split('load average:')[-1].strip()}."
    )
    data = {"benchmark": "peers_stgcnn_train", "command": command_line(SCRIPT), "runs": results}
    data["shipped"] = shipped
    write_results(
        out, "peers_stgcnn_train", "Social-STGCNN's own training, run here",
        preamble, markdown_table(header, report_rows(results, shipped, table)), data,
    )  # fmt: skip


if __name__ == "__main__":
    run_script(main)
