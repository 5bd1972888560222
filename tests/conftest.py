"""Shared fixtures. ETH/UCY data comes from ``$CROWDGEO_DATA``, else ``../shared`` beside the
checkout, else the user cache that ``crowdgeo data fetch`` fills (~/.cache/crowdnav-geo/eth_ucy).

Tests that need the data fail (never skip) when it is missing, saying how to get it.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from crowdnav_geo.data.fetch import data_not_found_message, missing_files
from crowdnav_geo.data.recordings import DATA_ENV_VAR, default_cache_root

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "datasets" / "eth_ucy"


def data_candidates() -> list[tuple[str, Path]]:
    """Where the tests look for ETH/UCY, in order: ``$CROWDGEO_DATA`` alone if it is set."""
    env = os.environ.get(DATA_ENV_VAR)
    if env:
        return [(f"${DATA_ENV_VAR}", Path(env))]
    return [
        ("../shared beside the checkout", SHARED_DATA),
        ("the user cache", default_cache_root()),
    ]


def find_data_root() -> Path | None:
    """The first candidate folder holding all 24 ETH/UCY files, else None."""
    return next((root for _, root in data_candidates() if not missing_files(root)), None)


@pytest.fixture(scope="session")
def data_root() -> Path:
    """The ETH/UCY folder; fails the test loudly (never skips) if it is missing."""
    root = find_data_root()
    if root is None:
        pytest.fail(data_not_found_message(data_candidates()), pytrace=False)
    return root


@pytest.fixture(autouse=True, scope="session")
def _point_loader_at_the_data() -> None:
    root = find_data_root()
    if root is not None:
        os.environ.setdefault(DATA_ENV_VAR, str(root))


# The paper's counts: windows / pedestrian-windows / max pedestrians in a window.
PAPER_COUNTS: dict[str, dict[str, tuple[int, int, int]]] = {
    "eth": {"train": (2785, 29809, 57), "val": (660, 5349, 42), "test": (70, 181, 5)},
    "hotel": {"train": (2594, 29152, 57), "val": (621, 5136, 42), "test": (301, 1053, 8)},
    "univ": {"train": (2076, 9231, 14), "val": (530, 2708, 13), "test": (947, 24334, 57)},
    "zara1": {"train": (2322, 28010, 57), "val": (605, 5118, 42), "test": (602, 2253, 14)},
    "zara2": {"train": (2112, 25507, 57), "val": (501, 4173, 42), "test": (921, 5833, 14)},
}


@pytest.fixture(scope="session")
def paper_counts() -> dict[str, dict[str, tuple[int, int, int]]]:
    """The paper's table: windows / pedestrian-windows / max pedestrians per split part."""
    return PAPER_COUNTS
