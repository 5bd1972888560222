"""The local backend: atomic trial folders, skipping finished trials, resuming interrupted ones."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.scaleout import Trial, TrialError, run_trials
from crowdnav_geo.scaleout.trial import run_packed, unpack


def runs(counter: Path, name: str) -> int:
    path = counter / f"{name}.runs"
    return len(path.read_text().splitlines()) if path.exists() else 0


def square_trials(tmp_path: Path, fail: dict[int, str] | None = None) -> list[Trial]:
    fail = fail or {}
    counter = str(tmp_path / "counter")
    return [
        Trial(
            f"sq{v}",
            "scaleout_trials:square",
            {"value": v, "counter_dir": counter, "fail": fail.get(v)},
            str(tmp_path / "out" / f"sq{v}"),
        )
        for v in range(4)
    ]


def test_runs_every_trial_then_skips_the_finished(tmp_path: Path) -> None:
    trials = square_trials(tmp_path)
    outcomes = run_trials(trials, jobs=2, progress=False)
    assert [o.status for o in outcomes] == ["done"] * 4
    assert [o.result["square"] for o in outcomes] == [0, 1, 4, 9]
    assert {o.key for o in outcomes} == {t.key for t in trials}
    cards = [Path(t.output_dir) / "card.json" for t in trials]
    mtimes = [c.stat().st_mtime_ns for c in cards]
    # no staging folders left behind
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["sq0", "sq1", "sq2", "sq3"]

    again = run_trials(trials, jobs=2, progress=False)
    assert [o.status for o in again] == ["skipped"] * 4
    assert [o.result["square"] for o in again] == [0, 1, 4, 9]  # the cards
    assert [c.stat().st_mtime_ns for c in cards] == mtimes
    assert [runs(tmp_path / "counter", f"square{v}") for v in range(4)] == [1, 1, 1, 1]


@pytest.mark.parametrize("fail", ["sigkill", "raise"])
def test_failed_trial_fails_alone_and_reruns_on_resume(tmp_path: Path, fail: str) -> None:
    trials = square_trials(tmp_path, {1: fail})
    with pytest.raises(TrialError, match=r"1 of 4 trials failed \(sq1\)") as caught:
        run_trials(trials, jobs=2, progress=False)
    statuses = {o.key: o.status for o in caught.value.outcomes}
    assert statuses == {"sq0": "done", "sq1": "failed", "sq2": "done", "sq3": "done"}
    error = caught.value.outcomes[1].error or ""
    assert ("SIGKILL" in error) if fail == "sigkill" else ("fails on its first run" in error)
    # the failed trial wrote part of its folder, in staging only: the final folder is absent
    assert not Path(trials[1].output_dir).exists()
    assert (trials[1].staging / "part.txt").read_text() == "1 run 1\n"

    outcomes = run_trials(trials, jobs=2, progress=False)
    assert [o.status for o in outcomes] == ["skipped", "done", "skipped", "skipped"]
    assert outcomes[1].result == {**outcomes[1].result, "square": 1, "runs": 2}
    assert [runs(tmp_path / "counter", f"square{v}") for v in range(4)] == [1, 2, 1, 1]
    assert not trials[1].staging.exists()


def test_killed_sweep_resumes_the_interrupted_trial_from_its_state(tmp_path: Path) -> None:
    """SIGKILL the whole sweep (driver and workers) mid-trial, then run it again."""
    counter = tmp_path / "counter"
    script = textwrap.dedent(
        f"""
        from crowdnav_geo.scaleout import Trial, run_trials
        trials = [
            Trial("short", "scaleout_trials:steps",
                  {{"name": "short", "total": 3, "counter_dir": {str(counter)!r}}},
                  {str(tmp_path / "out" / "short")!r}),
            Trial("long", "scaleout_trials:steps",
                  {{"name": "long", "total": 5, "counter_dir": {str(counter)!r}, "hang_at": 2}},
                  {str(tmp_path / "out" / "long")!r}),
        ]
        run_trials(trials, jobs=2, progress=False)
        """
    )
    process = subprocess.Popen(
        [sys.executable, "-c", script], start_new_session=True, env=dict(os.environ)
    )
    deadline = time.monotonic() + 120
    short_card = tmp_path / "out" / "short" / "card.json"
    while not ((counter / "long.hanging").exists() and short_card.exists()):
        assert process.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < deadline, "the sweep did not reach the kill point in 120 s"
        time.sleep(0.1)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert not (tmp_path / "out" / "long").exists()  # only its staging folder
    mtime = short_card.stat().st_mtime_ns

    trials = [
        Trial(
            "short",
            "scaleout_trials:steps",
            {"name": "short", "total": 3, "counter_dir": str(counter)},
            str(tmp_path / "out" / "short"),
        ),
        Trial(
            "long",
            "scaleout_trials:steps",
            {"name": "long", "total": 5, "counter_dir": str(counter), "hang_at": 2},
            str(tmp_path / "out" / "long"),
        ),
    ]
    outcomes = run_trials(trials, jobs=2, progress=False)
    assert [o.status for o in outcomes] == ["skipped", "done"]
    assert outcomes[1].result == {"name": "long", "started_at": 2, "done": 5, "runs": 2}
    assert runs(counter, "short") == 1
    assert short_card.stat().st_mtime_ns == mtime


def test_rerun_replaces_finished_folders(tmp_path: Path) -> None:
    trials = square_trials(tmp_path)[:2]
    run_trials(trials, jobs=1, progress=False)
    outcomes = run_trials(trials, jobs=1, progress=False, rerun=True)
    assert [o.status for o in outcomes] == ["done", "done"]
    assert [o.result["runs"] for o in outcomes] == [2, 2]
    card = json.loads((Path(trials[0].output_dir) / "card.json").read_text())
    assert card["runs"] == 2
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["sq0", "sq1"]


def test_unfinished_folder_from_a_non_atomic_writer_is_resumed(tmp_path: Path) -> None:
    folder = tmp_path / "out" / "long"
    folder.mkdir(parents=True)
    (folder / "state.json").write_text(json.dumps({"done": 4}))
    trial = Trial(
        "long",
        "scaleout_trials:steps",
        {"name": "long", "total": 5, "counter_dir": str(tmp_path / "c")},
        str(folder),
    )
    (outcome,) = run_trials([trial], progress=False)
    assert outcome.result["started_at"] == 4
    assert (folder / "card.json").is_file()


def test_a_function_that_writes_no_card_fails(tmp_path: Path) -> None:
    trial = Trial("broken", "scaleout_trials:no_card", {}, str(tmp_path / "broken"))
    (outcome,) = run_trials([trial], progress=False, raise_on_failure=False)
    assert outcome.status == "failed"
    assert "returned without writing card.json" in (outcome.error or "")
    assert not (tmp_path / "broken").exists()


def test_packed_files_land_in_the_output_folder(tmp_path: Path) -> None:
    """The path of a Ray node without the driver's disk: run in temp, send files, write here."""
    (trial,) = square_trials(tmp_path)[2:3]
    outcome, files = run_packed(trial)
    assert outcome.status == "done"
    assert sorted(files) == ["card.json", "part.txt"]
    assert not Path(trial.output_dir).exists()
    unpack(trial, files)
    assert json.loads((Path(trial.output_dir) / "card.json").read_text())["square"] == 4
    assert not trial.staging.exists()


def test_bad_input_is_a_config_error(tmp_path: Path) -> None:
    out = str(tmp_path / "a")
    with pytest.raises(ConfigError, match=r"package\.module:function"):
        Trial("a", "no_colon", {}, out)
    with pytest.raises(ConfigError, match="not JSON-able"):
        Trial("a", "m:f", {"x": object()}, out)
    with pytest.raises(ConfigError, match="must not hold 'output_dir'"):
        Trial("a", "m:f", {"output_dir": "x"}, out)
    with pytest.raises(ConfigError, match="share the same key"):
        run_trials([Trial("a", "m:f", {}, out), Trial("a", "m:f", {}, out + "2")], progress=False)
    with pytest.raises(ConfigError, match="share the same path"):
        run_trials([Trial("a", "m:f", {}, out), Trial("b", "m:f", {}, out)], progress=False)
    with pytest.raises(ConfigError, match="unknown backend 'dask'"):
        run_trials([], backend="dask", progress=False)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="needs the ray backend"):
        run_trials([], address="auto", progress=False)
    with pytest.raises(ConfigError, match="jobs must be >= 1"):
        run_trials([], jobs=0, progress=False)
    (outcome,) = run_trials(
        [Trial("a", "scaleout_trials:nothing_here", {}, out)],
        progress=False,
        raise_on_failure=False,
    )
    assert "has no function 'nothing_here'" in (outcome.error or "")
