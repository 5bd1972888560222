import json
import subprocess
import sys
from pathlib import Path


def test_stats_json_cli(data_root: Path, paper_counts: dict) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "crowdnav_geo.cli",
            "data",
            "stats",
            "--root",
            str(data_root),
            "--json",
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    stats = json.loads(out)
    for scene, parts in paper_counts.items():
        for part, (windows, peds, most) in parts.items():
            assert stats[scene][part] == {
                "windows": windows,
                "pedestrians": peds,
                "max_pedestrians": most,
            }


def test_help_lists_commands() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "crowdnav_geo.cli", "--help"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert "data" in out and "demo" in out
