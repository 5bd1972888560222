"""The training-seed table: per-seed rows, mean ± std, and its errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdnav_geo.envs.metrics import mcnemar_exact, paired_outcomes
from crowdnav_geo.errors import ConfigError
from crowdnav_geo.policies.seed_table import (
    main,
    paired_table,
    read_result,
    seed_table,
    summarise,
)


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


def _evaluated(tmp_path, name, seed, successes):
    """An ``evaluate --out`` file with the given per-episode successes."""
    episodes = [{"success": bool(v), "collision": not v} for v in successes]
    n = len(episodes)
    rate = sum(successes) / n
    data = {
        "policy": name,
        "training_seed": seed,
        "episodes": n,
        "first_seed": 10000,
        "metrics": {"success_rate": rate, "collision_rate": 1 - rate, "intrusion_ratio": 0.0},
        "per_episode": episodes,
    }
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


def test_mcnemar_exact_known_values_and_bad_counts():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(5, 0) == pytest.approx(2 / 32)  # 2 * P(X <= 0), X ~ Bin(5, 1/2)
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(35, 13) == pytest.approx(0.00209, abs=1e-5)
    with pytest.raises(ValueError, match=">= 0"):
        mcnemar_exact(-1, 2)


def test_paired_outcomes_count_the_discordant_episodes():
    a = [{"success": v} for v in (1, 1, 0, 1, 0)]
    b = [{"success": v} for v in (1, 0, 0, 0, 1)]
    count, only_a, only_b, p = paired_outcomes(a, b)
    assert (count, only_a, only_b) == (5, 2, 1) and p == pytest.approx(1.0)


def test_paired_table_pairs_the_same_training_seed(tmp_path, capsys):
    ours = [
        read_result(_evaluated(tmp_path, "gnn0", 0, [1] * 8 + [0, 1])),
        read_result(_evaluated(tmp_path, "gnn1", 1, [1] * 10)),
    ]
    theirs = [read_result(_evaluated(tmp_path, "none1", 1, [0] * 6 + [1] * 4))]
    assert ours[0]["seed"] == 0 and len(ours[0]["per_episode"]) == 10
    table = paired_table({"gnn": ours, "none": theirs})
    assert table is not None
    assert "| gnn vs none | 1 | 10 | 6 / 0 (p = 0.0312) | 0 / 6 (p = 0.0312) |" in table
    assert "| 0 |" not in table  # seed 0 has no partner
    card = read_result(_card(tmp_path, "carded", 1, 0.9, episodes=10))
    assert card["per_episode"] is None
    assert paired_table({"gnn": ours, "none": [card]}) is None
    assert main(["--group", "gnn", *(r["source"] for r in ours), "--group", "none",
                 theirs[0]["source"]]) == 0  # fmt: skip
    assert "Paired over the same test episodes" in capsys.readouterr().out


def test_a_result_whose_episodes_do_not_match_its_count_is_refused(tmp_path):
    path = _evaluated(tmp_path, "short", 0, [1, 0, 1])
    data = json.loads(path.read_text())
    data["episodes"] = 4
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="3 per-episode outcomes for 4 episodes"):
        read_result(path)
