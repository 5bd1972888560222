"""The training-seed table: per-seed rows, mean ± std, and its errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.policies.seed_table import main, read_result, seed_table, summarise


def _card(tmp_path, name, seed, success, episodes=1000):
    result = {
        "episodes": episodes,
        "first_seed": 10000,
        "metrics": {
            "success_rate": success,
            "collision_rate": 1 - success,
            "intrusion_ratio": 0.03,
            "success_ci": [success - 0.01, success + 0.01],
        },
    }
    path = tmp_path / name / "card.json"
    path.parent.mkdir()
    path.write_text(json.dumps({"seed": seed, "eval": result}))
    return path


def test_mean_and_std_over_seeds(tmp_path):
    results = [read_result(_card(tmp_path, f"a{s}", s, v)) for s, v in ((0, 0.98), (1, 0.96))]
    summary = summarise({"gnn": results})["gnn"]
    assert summary["seeds"] == [0, 1]
    mean, std = summary["success_rate"]
    assert mean == pytest.approx(0.97) and std == pytest.approx(0.02 / 2**0.5)
    table = seed_table({"gnn": results})
    assert "| gnn | 1 | 0.960 [0.950, 0.970] |" in table
    assert "gnn, mean ± std over 2 seeds | [0, 1] | 0.970 ± 0.014 |" in table


def test_a_committed_study_cell_reads_with_its_agents_seed():
    cell = "docs/results/navigation/CrowdGeo-CrowdNav-v0__ppo_residual_mpc_crowdnav_gnn__gnn.json"
    result = read_result(Path(cell))
    assert result["seed"] == 0 and result["episodes"] == 1000 and result["first_seed"] == 10000


def test_results_from_other_test_sets_or_without_eval_are_refused(tmp_path, capsys):
    short = read_result(_card(tmp_path, "short", 0, 0.9, episodes=500))
    full = read_result(_card(tmp_path, "full", 1, 0.9))
    with pytest.raises(ConfigError, match="different test sets"):
        summarise({"x": [short, full]})
    empty = tmp_path / "empty.json"
    empty.write_text(json.dumps({"seed": 0, "eval": None}))
    with pytest.raises(ConfigError, match="no test result"):
        read_result(empty)
    with pytest.raises(SystemExit):
        main(
            [
                "--group",
                "x",
                str(tmp_path / "short" / "card.json"),
                str(tmp_path / "full" / "card.json"),
            ]
        )
    assert "different test sets" in capsys.readouterr().err
