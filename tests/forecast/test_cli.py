"""``crowdgeo forecast`` end to end on the real data (tiny epoch counts)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdnav_geo.cli import main


def run_json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_train_then_evaluate(
    data_root: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    card = run_json(
        capsys,
        [
            "forecast",
            "train",
            "--scene",
            "eth",
            "--epochs",
            "1",
            "--graph",
            "view",
            "--out",
            str(out),
            "--no-progress",
            "--json",
        ],
    )
    assert card["config"]["graph"]["graph"] == "view" and card["epochs_run"] == 1
    assert card["metrics"]["test"]["pedestrian_windows"] == 181
    assert (out / "weights.pt").is_file() and (out / "card.json").is_file()
    metrics = run_json(
        capsys,
        [
            "forecast",
            "evaluate",
            "--scene",
            "eth",
            "--weights",
            str(out / "weights.pt"),
            "--seeds",
            "0",
            "--json",
        ],
    )
    assert metrics["ade"]["per_seed"] == [card["metrics"]["test"]["ade"]["per_seed"][0]]


def test_evaluate_baseline_and_bad_config(
    data_root: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    metrics = run_json(
        capsys,
        ["forecast", "evaluate", "--scene", "hotel", "--forecaster", "constant_velocity", "--json"],
    )
    assert metrics["pedestrian_windows"] == 1053 and metrics["nll"] is None
    code = main(
        [
            "forecast",
            "train",
            "--scene",
            "eth",
            "--out",
            str(tmp_path),
            "--config",
            '{"learning_rate": 0.1}',
        ]
    )
    assert code == 2
    assert "unknown key 'learning_rate'" in capsys.readouterr().err


def test_table_render_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "table.md"
    results = run_json(
        capsys,
        [
            "forecast",
            "table",
            "--render-only",
            "--models-dir",
            str(tmp_path / "none"),
            "--out",
            str(out),
            "--json",
        ],
    )
    assert out.is_file() and out.with_suffix(".json").is_file()
    names = [row["row"] for row in results["rows"]]
    assert "G3 approach (text), K1" in names and "G3 approach (formula), K2" in names
    assert "0.45/0.76" in out.read_text()  # the measured reference average


def test_plots(data_root: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for figure in ("1", "3"):
        path = tmp_path / f"figure{figure}.png"
        assert (
            main(["forecast", "plot", "--figure", figure, "--scene", "eth", "--out", str(path)])
            == 0
        )
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_evaluate_with_step_correlation(
    data_root: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["forecast", "evaluate", "--scene", "zara1", "--seeds", "0", "--json"]
    fitted = run_json(capsys, [*base, "--step-correlation", "fit"])
    assert 0.3 < fitted["step_correlation"] < 0.99
    fixed = run_json(capsys, [*base, "--step-correlation", str(fitted["step_correlation"])])
    assert fixed["ade"] == fitted["ade"]
    assert "step_correlation" not in run_json(capsys, base)
    with pytest.raises(SystemExit):
        main([*base, "--step-correlation", "1.5"])
    assert "expected 'fit' or a number in [-1, 1]" in capsys.readouterr().err
    code = main([*base, "--forecaster", "constant_velocity", "--step-correlation", "fit"])
    assert code == 2 and "positive-definite covariance" in capsys.readouterr().err
