"""Where the tests and `crowdgeo data stats` look for ETH/UCY; what they say when it is missing."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from crowdnav_geo.data.fetch import data_not_found_message, missing_files

REPO = Path(__file__).resolve().parents[2]


def _root_conftest() -> ModuleType:
    spec = importlib.util.spec_from_file_location("_root_conftest", REPO / "tests" / "conftest.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _linked_copy(data_root: Path, folder: Path) -> Path:
    folder.mkdir(parents=True)
    for part in ("all_data", "train", "val"):
        (folder / part).symlink_to(data_root / part, target_is_directory=True)
    return folder


def _clean_env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "CROWDGEO_DATA"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "empty-cache")
    return env


def test_fixture_falls_back_to_the_user_cache(
    data_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    conftest = _root_conftest()
    monkeypatch.delenv("CROWDGEO_DATA", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(conftest, "SHARED_DATA", tmp_path / "no-shared")
    assert conftest.find_data_root() is None
    cache = _linked_copy(data_root, tmp_path / "cache" / "crowdnav-geo" / "eth_ucy")
    assert conftest.find_data_root() == cache
    shared = _linked_copy(data_root, tmp_path / "shared")
    monkeypatch.setattr(conftest, "SHARED_DATA", shared)
    assert conftest.find_data_root() == shared  # ../shared comes before the cache
    monkeypatch.setenv("CROWDGEO_DATA", str(tmp_path / "nowhere"))
    assert conftest.find_data_root() is None  # an explicit setting is never second-guessed


def test_missing_data_advice_names_the_fixes(tmp_path: Path) -> None:
    assert len(missing_files(tmp_path)) == 24
    message = data_not_found_message([("the user cache", tmp_path)])
    assert "crowdgeo data fetch" in message and "CROWDGEO_DATA=" in message
    assert f"{tmp_path} (24 of 24 files missing)" in message


def test_a_data_test_fails_not_skips_without_data(tmp_path: Path) -> None:
    env = _clean_env(tmp_path)
    env["CROWDGEO_DATA"] = str(tmp_path / "nowhere")
    test = "tests/data/test_reader.py::test_reads_every_shipped_recording"
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", test],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 1, run.stdout
    assert "1 error" in run.stdout and "skipped" not in run.stdout
    assert "crowdgeo data fetch" in run.stdout and "CROWDGEO_DATA=" in run.stdout


def test_data_stats_without_data_says_how_to_get_it(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "crowdnav_geo.cli", "data", "stats"],
        env=_clean_env(tmp_path),
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2 and not run.stdout
    assert run.stderr.startswith("crowdgeo: error: ETH/UCY data not found")
    assert "crowdgeo data fetch" in run.stderr and "CROWDGEO_DATA=" in run.stderr
    assert "Traceback" not in run.stderr and len(run.stderr.splitlines()) == 1
