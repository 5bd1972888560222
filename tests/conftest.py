"""Shared fixtures. The ETH/UCY data comes from ``$CROWDGEO_DATA`` or ``../shared`` beside the checkout.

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
