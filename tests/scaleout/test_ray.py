"""The ray backend on a local Ray instance with 2 CPUs (Ray is in the ``all`` extra)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdnav_geo.scaleout import Trial, TrialError, run_trials

from .test_local import runs, square_trials


def test_ray_runs_like_local(tmp_path: Path, local_ray: None) -> None:
    outcomes = run_trials(square_trials(tmp_path / "ray"), backend="ray", progress=False)
    local = run_trials(square_trials(tmp_path / "local"), backend="local", progress=False)
    assert [o.status for o in outcomes] == ["done"] * 4
    assert [o.result["square"] for o in outcomes] == [o.result["square"] for o in local]


@pytest.mark.parametrize("fail", ["sigkill", "raise"])
def test_ray_trial_killed_midway_resumes_and_finished_ones_are_not_rerun(
    tmp_path: Path, local_ray: None, fail: str
) -> None:
    trials = square_trials(tmp_path, {2: fail})
    with pytest.raises(TrialError, match=r"1 of 4 trials failed \(sq2\)") as caught:
        run_trials(trials, backend="ray", progress=False)
    error = caught.value.outcomes[2].error or ""
    assert ("WorkerCrashedError" in error) if fail == "sigkill" else ("first run" in error)
    assert not Path(trials[2].output_dir).exists()
    assert (trials[2].staging / "part.txt").exists()
    mtimes = [(Path(t.output_dir) / "card.json").stat().st_mtime_ns for t in trials if t.finished]

    outcomes = run_trials(trials, backend="ray", progress=False)
    assert [o.status for o in outcomes] == ["skipped", "skipped", "done", "skipped"]
    assert outcomes[2].result["runs"] == 2
    assert [runs(tmp_path / "counter", f"square{v}") for v in range(4)] == [1, 1, 2, 1]
    cards = [Path(t.output_dir) / "card.json" for t in trials if t.key != "sq2"]
    assert [c.stat().st_mtime_ns for c in cards] == mtimes


def test_relative_output_folders_land_beside_the_caller(
    tmp_path: Path, local_ray: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ray workers run in another directory: relative folders are the caller's."""
    monkeypatch.chdir(tmp_path)
    counter = str(tmp_path / "c")  # absolute: workers do not share the caller's directory
    trial = Trial("sq5", "scaleout_trials:square", {"value": 5, "counter_dir": counter}, "rel/sq5")
    (outcome,) = run_trials([trial], backend="ray", progress=False)
    assert outcome.output_dir == str(tmp_path / "rel" / "sq5")
    assert json.loads((tmp_path / "rel" / "sq5" / "card.json").read_text())["square"] == 25
