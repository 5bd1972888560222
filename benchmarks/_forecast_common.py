"""Shared helpers of the forecast benchmarks: timing, a markdown table, JSON beside it."""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from crowdnav_geo.io import atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import command_line, output_folder

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "datasets" / "eth_ucy"

# Like tests/conftest.py: use ../shared beside the checkout unless CROWDGEO_DATA says otherwise.
if "CROWDGEO_DATA" not in os.environ and SHARED_DATA.is_dir():
    os.environ["CROWDGEO_DATA"] = str(SHARED_DATA)


def timed(fn: Callable[[], Any], repeats: int, warmup: int = 3) -> np.ndarray:
    """Wall times [s] of ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = np.empty(repeats)
    for k in range(repeats):
        start = time.perf_counter()
        fn()
        times[k] = time.perf_counter() - start
    return times


def write_results(
    out: Path, name: str, title: str, header: list[str], rows: list[list[str]], data: Any
) -> None:
    """Print a markdown table and write ``<out>/<name>.{md,json}`` atomically."""
    lines = [
        f"# {title}",
        "",
        f"Machine: {platform.processor() or platform.machine()}, "
        f"{platform.platform()}. Command: `{command_line(f'benchmarks/{name}.py')}`.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    folder = output_folder(out)
    atomic_write_text(folder / f"{name}.md", text)
    atomic_write_json(folder / f"{name}.json", data)
    print(f"wrote {folder / name}.md and .json")
