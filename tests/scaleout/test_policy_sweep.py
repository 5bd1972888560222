"""``crowdgeo policy sweep``: the algorithm x forecaster x seed grid as trials."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdnav_geo.cli import main
from crowdnav_geo.errors import ConfigError
from crowdnav_geo.scaleout.policy_sweep import TRAIN_FUNC, sweep_trials


def test_grid_has_one_trial_per_point() -> None:
    trials = sweep_trials("out", ["ppo", "sac"], ["gnn", "linear"], [0, 1], total_timesteps=10)
    assert len(trials) == 8
    assert trials[0].key == "ppo/gnn/seed0"
    assert trials[-1].key == "sac/linear/seed1"
    assert Path(trials[3].output_dir) == Path("out/ppo-linear-seed1")
    assert trials[3].kwargs == {
        "algo": "ppo",
        "forecaster": "linear",
        "seed": 1,
        "total_timesteps": 10,
    }
    assert {t.func for t in trials} == {TRAIN_FUNC}
    with pytest.raises(ConfigError, match="seeds is empty"):
        sweep_trials("out", ["ppo"], ["gnn"], [])
    with pytest.raises(ConfigError, match="forecasters repeats a value"):
        sweep_trials("out", ["ppo"], ["gnn", "gnn"], [0])


def sweep_args(out: Path, *extra: str) -> list[str]:
    return [
        "policy",
        "sweep",
        "--out",
        str(out),
        "--forecasters",
        "gnn",
        "constant_velocity",
        "--seeds",
        "0",
        "1",
        "--timesteps",
        "128",
        "--trial-func",
        "scaleout_trials:fake_agent",
        "--no-progress",
        *extra,
    ]


def test_sweep_command_runs_the_grid_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    assert main(sweep_args(out, "--jobs", "2")) == 0
    summary = json.loads((out / "sweep.json").read_text())
    assert [t["key"] for t in summary["trials"]] == [
        "ppo/gnn/seed0",
        "ppo/gnn/seed1",
        "ppo/constant_velocity/seed0",
        "ppo/constant_velocity/seed1",
    ]
    assert summary["failed"] == []
    assert {t["card"]["timesteps"] for t in summary["trials"]} == {128}
    assert summary["trials"][1]["card"]["score"] == summary["trials"][0]["card"]["score"] + 1
    assert "ppo/gnn/seed0: done" in capsys.readouterr().out

    assert main(sweep_args(out, "--jobs", "2")) == 0  # again: every agent is skipped
    assert "ppo/gnn/seed0: skipped" in capsys.readouterr().out
    counts = sorted(p.read_text().count("\n") for p in (out / "runs").glob("*.runs"))
    assert counts == [1, 1, 1, 1]
    assert json.loads((out / "sweep.json").read_text()) == summary


def test_sweep_command_rejects_bad_options(tmp_path: Path) -> None:
    assert main(sweep_args(tmp_path, "--timesteps", "0")) == 2
    assert main(sweep_args(tmp_path, "--address", "auto")) == 2  # needs --backend ray


def test_sweep_trains_a_real_agent(tmp_path: Path) -> None:
    """The default trial function: one small PPO agent through the local backend."""
    out = tmp_path / "agents"
    argv = ["policy", "sweep", "--out", str(out), "--forecasters", "constant_velocity"]
    argv += ["--seeds", "3", "--timesteps", "64", "--n-envs", "1", "--eval-episodes", "2"]
    assert main([*argv, "--no-progress"]) == 0
    folder = out / "ppo-constant_velocity-seed3"
    assert sorted(p.name for p in out.iterdir()) == [folder.name, "sweep.json"]
    card = json.loads((folder / "card.json").read_text())
    assert (folder / "model.zip").is_file()
    assert card["seed"] == 3
    assert card["config"]["forecast"]["name"] == "constant_velocity"
    assert card["eval"]["episodes"] == 2
