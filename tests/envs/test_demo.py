from __future__ import annotations

from pathlib import Path

from crowdnav_geo.cli import main


def test_demo_prints_the_table_and_writes_a_gif(tmp_path, capsys):
    gif = tmp_path / "demo.gif"
    assert main(["demo", "--episodes", "1", "--gif", str(gif)]) == 0
    out = capsys.readouterr().out
    assert "| predictive + gnn |" in out and "ADE [m]" in out
    assert gif.read_bytes()[:6] == b"GIF89a"


def test_demo_compares_forecasters_without_a_gif(capsys):
    assert main(["demo", "--episodes", "1", "--no-gif", "--forecasters", "none,oracle"]) == 0
    out = capsys.readouterr().out
    assert "| predictive + none |" in out and "| predictive + oracle |" in out


def test_env_list_and_eval(capsys):
    assert main(["env", "list"]) == 0
    out = capsys.readouterr().out
    assert "| CrowdGeo-v0 | circle_crossing | 10 |" in out and "CrowdGeo-Replay-v0" in out
    args = ["env", "eval", "--episodes", "1", "--forecasters", "none", "--config"]
    scenario = Path(__file__).resolve().parents[2] / "envs" / "circle_crossing_invisible.toml"
    assert main([*args, str(scenario)]) == 0
    assert "| predictive + none |" in capsys.readouterr().out
