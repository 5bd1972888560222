"""Make the trial functions of ``scaleout_trials.py`` importable in worker processes."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

HERE = str(Path(__file__).resolve().parent)


@pytest.fixture(autouse=True, scope="session")
def _trial_module_on_path() -> None:
    # Ray workers and subprocesses see PYTHONPATH; local worker processes get sys.path.
    if HERE not in sys.path:
        sys.path.insert(0, HERE)
    paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    if HERE not in paths:
        os.environ["PYTHONPATH"] = os.pathsep.join([HERE, *paths])


@pytest.fixture(scope="session")
def local_ray() -> Iterator[None]:
    """One local Ray instance with 2 CPUs for the session (a start takes several seconds)."""
    import ray

    from crowdnav_geo.scaleout.ray_backend import start_local

    start_local(2, log_to_driver=False)
    yield
    ray.shutdown()
