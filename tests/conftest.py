"""Shared fixtures. ETH/UCY data comes from ``$CROWDGEO_DATA`` or ``../shared`` beside the checkout.

Tests that need the data fail (never skip) when it is missing.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "datasets" / "eth_ucy"


def _data_root() -> Path:
    env = os.environ.get("CROWDGEO_DATA")
    return Path(env) if env else SHARED_DATA


@pytest.fixture(scope="session")
def data_root() -> Path:
    """The ETH/UCY folder; fails the test loudly if it is missing."""
    root = _data_root()
    if not (root / "all_data").is_dir():
        pytest.fail(
            f"ETH/UCY data not found at {root}. Set CROWDGEO_DATA or place ../shared beside the "
            "checkout (run `crowdgeo data fetch` for a user cache).",
            pytrace=False,
        )
    return root


@pytest.fixture(autouse=True, scope="session")
def _point_loader_at_shared_data() -> None:
    os.environ.setdefault("CROWDGEO_DATA", str(_data_root()))


# PAPER.md: windows / pedestrian-windows / max pedestrians in a window.
PAPER_COUNTS: dict[str, dict[str, tuple[int, int, int]]] = {
    "eth": {"train": (2785, 29809, 57), "val": (660, 5349, 42), "test": (70, 181, 5)},
    "hotel": {"train": (2594, 29152, 57), "val": (621, 5136, 42), "test": (301, 1053, 8)},
    "univ": {"train": (2076, 9231, 14), "val": (530, 2708, 13), "test": (947, 24334, 57)},
    "zara1": {"train": (2322, 28010, 57), "val": (605, 5118, 42), "test": (602, 2253, 14)},
    "zara2": {"train": (2112, 25507, 57), "val": (501, 4173, 42), "test": (921, 5833, 14)},
}


@pytest.fixture(scope="session")
def paper_counts() -> dict[str, dict[str, tuple[int, int, int]]]:
    """PAPER.md's table: windows / pedestrian-windows / max pedestrians per split part."""
    return PAPER_COUNTS
