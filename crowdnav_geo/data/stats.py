"""Window counts per leave-one-out split: the table PAPER.md says a correct loader reproduces."""

from __future__ import annotations

import os
from typing import TypedDict

from crowdnav_geo.data.recordings import SCENES, SPLIT_PARTS
from crowdnav_geo.data.windows import WindowSet, load_windows


class PartStats(TypedDict):
    """Counts of one split part."""

    windows: int
    pedestrians: int
    max_pedestrians: int


def window_stats(windows: WindowSet) -> PartStats:
    """Windows, pedestrian-windows and the largest pedestrian count of one window set."""
    num_peds = windows.num_peds
    return PartStats(
        windows=len(windows),
        pedestrians=int(num_peds.sum()),
        max_pedestrians=int(num_peds.max()) if len(windows) else 0,
    )


def split_stats(root: str | os.PathLike[str] | None = None) -> dict[str, dict[str, PartStats]]:
    """``{scene: {part: PartStats}}`` for the 5 scenes x (train, val, test)."""
    return {
        scene: {part: window_stats(load_windows(scene, part, root)) for part in SPLIT_PARTS}
        for scene in SCENES
    }


def stats_markdown(stats: dict[str, dict[str, PartStats]]) -> str:
    """The counts as a markdown table, cells ``windows / pedestrians / max``."""
    lines = ["| split | " + " | ".join(SPLIT_PARTS) + " |", "|---" * (len(SPLIT_PARTS) + 1) + "|"]
    for scene, parts in stats.items():
        cells = [
            f"{s['windows']} / {s['pedestrians']} / {s['max_pedestrians']}"
            for s in (parts[p] for p in SPLIT_PARTS)
        ]
        lines.append(f"| {scene} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
