"""The navigation study: resumable cells, identical to one uninterrupted run, and the report."""

from __future__ import annotations

import crowdnav_geo.policies.study as study
from crowdnav_geo.policies.evaluation import evaluate_policy


def test_cells_resume_extend_and_match_one_run(tmp_path, monkeypatch):
    monkeypatch.setattr(study, "CELL_DIR", tmp_path / "navigation")
    monkeypatch.setattr(study, "RESULTS", tmp_path)
    cell = study.Cell("CrowdNav", "predictive", "none")
    first = study.run_cell(cell, episodes=1, chunk=1)
    assert first["episodes"] == 1
    extended = study.run_cell(cell, episodes=3, chunk=2)  # resumes at episode 1
    direct = evaluate_policy(
        "predictive", "CrowdGeo-CrowdNav-v0", episodes=3, seed=10_000, forecaster="none"
    )
    assert [e["steps"] for e in extended["per_episode"]] == [
        e["steps"] for e in direct["per_episode"]
    ]
    assert extended["metrics"]["success_ci"][0] <= extended["metrics"]["success_rate"]
    report = study.write_report(study.all_cells()).read_text()
    assert "| predictive + none | 3 |" in report
    assert "Not run:" in report and "SARL" in report


def test_every_cell_is_listed_once_and_reactive_planners_run_once():
    cells = study.all_cells()
    keys = [c.key for c in cells]
    assert len(keys) == len(set(keys))
    assert not [c for c in cells if c.policy in study.REACTIVE_PLANNERS and c.forecaster != "none"]
    assert {c.column for c in cells} == set(study.COLUMNS)


def test_cells_of_an_older_study_version_are_run_again(tmp_path, monkeypatch):
    import json

    monkeypatch.setattr(study, "CELL_DIR", tmp_path / "navigation")
    cell = study.Cell("CrowdNav", "goal", "none")
    stored = study.run_cell(cell, episodes=1, chunk=1)
    assert stored["version"] == study.STUDY_VERSION and study.load_cell(cell) is not None
    path = tmp_path / "navigation" / f"{cell.key}.json"
    path.write_text(json.dumps({**stored, "version": study.STUDY_VERSION - 1}))
    assert study.load_cell(cell) is None  # its numbers mean something else now


def test_paired_test_counts_the_discordant_episodes_of_the_same_seeds():
    _paired = study._paired

    def cell(successes):
        return {"per_episode": [{"success": s} for s in successes]}

    # 10 episodes solved only with the forecaster, none only without, 5 by both, 2 by neither
    ours = cell([True] * 10 + [True] * 5 + [False] * 2)
    theirs = cell([False] * 10 + [True] * 5 + [False] * 2)
    text = _paired(ours, theirs)
    assert "same 17 test episodes: 10 solved only with the forecaster, 0 only without" in text
    assert "p = 0.00195" in text  # 2 * 0.5**10
    # the same outcomes both ways: no evidence
    assert "p = 1)" in _paired(ours, ours)
    # a longer cell is compared on the episodes both ran
    assert "same 17 test episodes" in _paired(cell([True] * 30), theirs)


def test_study_check_reproduces_a_committed_cell():
    from crowdnav_geo.policies.study_check import check_cell

    cell = study.Cell("CrowdNav", "goal", "none")
    stored = study.load_cell(cell)
    assert stored is not None, "the committed study cells ship with the checkout"
    found = check_cell(cell.key, stored, episodes=3)
    assert found == {
        "cell": cell.key,
        "episodes": 3,
        "same_outcome": 3,
        "same_steps": 3,
        "identical": 3,
        "largest_difference": 0.0,
    }


def test_study_check_counts_what_differs():
    from crowdnav_geo.policies.study_check import compare_episodes

    base = {"success": True, "collision": False, "timeout": False, "steps": 10, "nav_time": 2.5}
    moved = {**base, "nav_time": 2.5 + 1e-9}
    failed = {**base, "success": False, "collision": True, "steps": 7}
    found = compare_episodes([base, base, base], [base, moved, failed])
    assert found["same_outcome"] == 2 and found["same_steps"] == 2 and found["identical"] == 1
    assert 0.0 < found["largest_difference"] < 1e-8
