"""Shared helpers of the peer benchmarks: finding a peer's checkout, alternating timings, results.

Each peer is a checkout of its public repository (see ``README.md`` beside this file) named by an
environment variable, or a folder under ``--peers`` (default ``/tmp/peers``); nothing of theirs is
copied here. Timings alternate ours and theirs repetition by repetition, so that a change of load
on the machine hits both, and report the median over repetitions.
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.io import atomic_write_json, atomic_write_text

#: Peer name -> (environment variable, folder under --peers, public repository).
PEERS = {
    "crowdnav": ("CROWDNAV_ROOT", "crowdnav", "github.com/vita-epfl/CrowdNav"),
    "crowdnav_pp": (
        "CROWDNAVPP_ROOT",
        "crowdnavpp",
        "github.com/Shuijing725/CrowdNav_Prediction_AttnGraph",
    ),
    "stgcnn": ("STGCNN_ROOT", "stgcnn", "github.com/abduallahmohamed/Social-STGCNN"),
}
DEFAULT_PEERS = Path("/tmp/peers")


def peer_root(name: str, peers: Path) -> Path:
    """The checkout of peer ``name`` (its environment variable, else ``peers/<folder>``).

    Raises:
        ConfigError: naming the variable, the folder and the repository when it is missing.
    """
    variable, folder, repository = PEERS[name]
    root = Path(os.environ.get(variable, peers / folder))
    if not root.is_dir():
        raise ConfigError(
            f"{name} checkout not found at {root}: clone {repository} there, or set {variable} "
            "to its folder (see benchmarks/peers/README.md)"
        )
    return root


def add_to_path(root: Path) -> None:
    """Make a peer checkout importable (its top-level packages), ahead of everything else."""
    text = str(root)
    if text not in sys.path:
        sys.path.insert(0, text)


def load_line() -> str:
    """``uptime``'s line (load averages), to print beside each result."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        averages = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
        return "load average: " + ", ".join(f"{a:.2f}" for a in averages)


def alternate(
    cases: dict[str, Callable[[int], float]], steps: int, repeats: int
) -> dict[str, list[float]]:
    """Run every case ``repeats`` times in turn (ours, theirs, ours, ...), each for ``steps``.

    Args:
        cases: name -> function running ``steps`` timed steps and returning the timed seconds.
        steps: Steps per repetition.
        repeats: Repetitions of every case.

    Returns:
        name -> steps/s of each repetition.
    """
    rates: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, run in cases.items():
            rates[name].append(steps / run(steps))
    return rates


def median(values: list[float]) -> float:
    """The median."""
    return float(statistics.median(values))


def paired_ratios(ours: list[float], theirs: list[float]) -> list[float]:
    """``ours[i] / theirs[i]`` per repetition.

    Each repetition times both back to back, so drifts in the machine's speed (other load, CPU
    frequency) cancel within a pair.
    """
    return [a / b for a, b in zip(ours, theirs, strict=True)]


def paired_summary(ours: list[float], theirs: list[float], digits: int = 2) -> str:
    """``median (min-max)`` of :func:`paired_ratios`, e.g. ``0.64x (0.55-0.71)``."""
    ratios = paired_ratios(ours, theirs)
    return f"{median(ratios):.{digits}f}x ({min(ratios):.{digits}f}-{max(ratios):.{digits}f})"


def timed_steps(step: Callable[[], bool], reset: Callable[[], None]) -> Callable[[int], float]:
    """A case for :func:`alternate`: ``step()`` (returning True at an episode end) timed alone.

    Resets run between episodes, outside the timing.
    """

    def run(steps: int) -> float:
        clock = time.perf_counter
        total = 0.0
        for _ in range(steps):
            start = clock()
            done = step()
            total += clock() - start
            if done:
                reset()
        return total

    return run


def write_results(
    out: Path, name: str, title: str, preamble: str, table: str, data: dict[str, Any]
) -> None:
    """Write ``<name>.md`` and ``<name>.json`` into ``out`` (atomically) and say so."""
    load = load_line()
    atomic_write_text(
        out / f"{name}.md",
        f"# {title}\n\n{preamble}\n\nMachine: {platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}. `uptime` after the run: `{load}`.\n\n{table}\n",
    )
    atomic_write_json(out / f"{name}.json", {**data, "uptime": load})
    print(f"wrote {out / (name + '.md')} and {out / (name + '.json')}")


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)
