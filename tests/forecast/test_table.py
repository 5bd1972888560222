"""The forecaster table: rows over seeds, trial specs, resumption, stale cards and rendering."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast.graphs import GRAPH_NUMERICS
from crowdnav_geo.forecast.table import (
    NOT_RUN,
    ROWS,
    SPLITS,
    TRIAL_FUNC,
    TableRow,
    collect_results,
    missing_sources,
    pending_trials,
    render_markdown,
    row_by_key,
    run_dir,
    run_table,
    run_trial,
    table_trials,
)
from crowdnav_geo.io import atomic_write_json


def fake_card(ade: float, val: float, current: bool = True, epochs: int = 250) -> dict[str, Any]:
    test = {
        "ade": {"mean": ade, "std": 0.001, "per_seed": [ade]},
        "fde": {"mean": 2 * ade, "std": 0.002, "per_seed": [2 * ade]},
        "ade_mean_forecast": ade + 0.2,
        "fde_mean_forecast": 2 * ade + 0.4,
        "nll": 1.0,
    }
    card: dict[str, Any] = {
        "metrics": {"test": test},
        "best_val_loss": val,
        "best_epoch": 100,
        "epochs_run": epochs,
        "train_seconds": 140.0,
    }
    if current:
        card["graph_numerics"] = GRAPH_NUMERICS
    return card


def test_rows_have_unique_keys_and_enough_seeds() -> None:
    keys = [row.key for row in ROWS]
    assert len(keys) == len(set(keys))
    assert row_by_key("complete-inverse").seeds >= 5 and row_by_key("view-inverse").seeds >= 5
    assert all(row.seeds >= 3 for row in ROWS if row.trained)
    assert row_by_key("constant_velocity").seed_list == (None,)
    with pytest.raises(ConfigError, match="tag"):
        TableRow("x", "complete", train_overrides={"flip_augment": True})


def test_train_overrides_reach_the_train_config() -> None:
    loop = TableRow(
        "loop",
        "complete",
        train_overrides={"network": {"residual_cv": True}, "mean_ade_weight": 0.5},
        tag="loop",
    )
    config = loop.train_config("hotel", seed=3, epochs=7)
    assert config.network.residual_cv and config.mean_ade_weight == 0.5
    assert (config.scene, config.seed, config.epochs, config.num_threads) == ("hotel", 3, 7, 1)
    assert loop.key == "complete-inverse-loop"
    assert row_by_key("complete-inverse-rfs").train_config("eth", 0).scale_augment == 0.2
    half = row_by_key("view-inverse-loop1-half-rot").train_config("zara1", 0)
    assert half.network.residual_cv and half.network.cv_fraction == 0.5
    assert half.rotation_augment and half.mean_ade_weight == 1.0 and half.graph.graph == "view"
    with pytest.raises(ConfigError, match="unknown key 'flipp'"):
        TableRow("bad", "complete", train_overrides={"flipp": True}, tag="b").train_config("eth", 0)


def test_trials_are_seed_major_with_seed_folders(tmp_path: Path) -> None:
    rows = [row_by_key("complete-inverse"), row_by_key("fov-inverse"), row_by_key("linear")]
    trials = table_trials(tmp_path, rows, epochs=250)
    assert len(trials) == 5 * 5 + 3 * 5 + 5
    assert [t.key for t in trials[:3]] == [
        "eth/complete-inverse/seed0",
        "hotel/complete-inverse/seed0",
        "univ/complete-inverse/seed0",
    ]
    assert trials[-1].key == "zara2/complete-inverse/seed4"
    first = trials[0]
    assert first.func == TRIAL_FUNC and "output_dir" not in first.kwargs
    assert first.output_dir == str(tmp_path / "eth-complete-inverse-seed0")
    assert str(run_dir(tmp_path, "eth", rows[2], None)).endswith("eth-linear")
    json.dumps(first.kwargs)  # JSON-able, as a scale-out trial needs
    only = table_trials(tmp_path, rows[:1], splits=["hotel"], seeds=[1, 3])
    assert [t.key for t in only] == ["hotel/complete-inverse/seed1", "hotel/complete-inverse/seed3"]


def test_finished_runs_are_skipped_and_stale_cards_rerun(tmp_path: Path) -> None:
    row = row_by_key("complete-inverse")
    trials = table_trials(tmp_path, [row], splits=["hotel"], seeds=[0, 1, 2])
    atomic_write_json(tmp_path / "hotel-complete-inverse-seed0" / "card.json", fake_card(0.4, -1))
    stale = tmp_path / "hotel-complete-inverse-seed1" / "card.json"
    atomic_write_json(stale, fake_card(0.4, -1, current=False))
    assert [t.key for t in pending_trials(trials, dry_run=True)] == [
        "hotel/complete-inverse/seed1",
        "hotel/complete-inverse/seed2",
    ]
    assert stale.is_file()
    pending_trials(trials)
    assert not stale.is_file()  # removed so that the run is made again


def test_collect_and_render_over_seeds(tmp_path: Path) -> None:
    row = row_by_key("complete-inverse")
    for split in SPLITS:
        for seed, (ade, val) in enumerate([(0.40, -1.7), (0.50, -1.9), (0.60, -1.8)]):
            folder = run_dir(tmp_path, split, row, seed)
            atomic_write_json(folder / "card.json", fake_card(ade, val))
    # A run with the old float32 graphs in the new layout, and one in the legacy layout.
    atomic_write_json(run_dir(tmp_path, "eth", row, 3) / "card.json", fake_card(9.0, -5, False))
    atomic_write_json(tmp_path / "eth-complete-inverse" / "card.json", fake_card(9.0, -5, False))
    view = row_by_key("view-inverse")
    atomic_write_json(run_dir(tmp_path, "hotel", view, 0) / "card.json", fake_card(0.3, -1))
    results = collect_results(tmp_path, [row, view, row_by_key("linear")])
    stgcnn = results["rows"][0]
    eth = stgcnn["per_split"]["eth"]
    assert eth["runs"] == 3 and set(eth["seeds"]) == {"0", "1", "2"}  # stale seed 3 ignored
    assert eth["ade"]["mean"] == pytest.approx(0.5) and eth["ade"]["std"] == pytest.approx(0.1)
    assert eth["ade_mean_forecast"]["mean"] == pytest.approx(0.7)
    assert eth["val_selected"]["seed"] == "1" and eth["val_selected"]["ade"] == 0.5
    assert stgcnn["average"]["ade"] == pytest.approx(0.5)
    assert stgcnn["average"]["val_selected_fde"] == pytest.approx(1.0)
    assert results["rows"][1]["average"]["ade"] is None  # one split only
    assert results["rows"][1]["per_split"]["hotel"]["ade"]["std"] is None  # one seed: no std
    text = render_markdown(results)
    assert "0.50±0.10 / 1.00±0.20" in text and "9.00" not in text
    assert "3/3/3/3/3 of 5" in text and "0/1/0/0/0 of 5" in text
    assert "0.50/1.00 [1]" in text  # the validation-selected seed's cell, labelled
    assert NOT_RUN in text and "Mean forecast" in text
    assert "0.70±0.10 / 1.40±0.20" in text


def test_baseline_trial_and_resume(data_root: Path, tmp_path: Path) -> None:
    folder = tmp_path / "zara1-linear"
    card = run_trial("linear", "zara1", str(folder), None, root=str(data_root))
    assert card["kind"] == "baseline" and card["row_key"] == "linear"
    test = card["metrics"]["test"]
    assert test["ade_mean_forecast"] == pytest.approx(test["ade"]["mean"], rel=1e-6)
    atomic_write_json(tmp_path / "zara1-fov-inverse-seed0" / "card.json", fake_card(0.4, -1))
    rows = [row_by_key("linear"), row_by_key("fov-inverse")]
    assert run_table(tmp_path, rows, ["zara1"], seeds=[0], root=str(data_root)) == []


@pytest.mark.slow
def test_run_trial_writes_a_current_card_and_the_table_resumes(
    data_root: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "hotel-complete-inverse-seed0"
    card = run_trial("complete-inverse", "hotel", str(folder), 0, epochs=1, root=str(data_root))
    assert card["graph_numerics"] == GRAPH_NUMERICS and card["epochs_run"] == 1
    assert card["row_key"] == "complete-inverse" and card["seed"] == 0
    assert json.loads((folder / "card.json").read_text())["best_val_loss"] == card["best_val_loss"]
    assert (folder / "weights.pt").is_file() and not (folder / "last.pt").exists()
    test = card["metrics"]["test"]
    assert test["ade"]["mean"] > 0 and test["ade_mean_forecast"] > 0
    rows = [row_by_key("complete-inverse")]
    assert run_table(tmp_path, rows, ["hotel"], epochs=1, seeds=[0], root=str(data_root)) == []
    results = collect_results(tmp_path, rows, epochs=1)
    assert results["rows"][0]["per_split"]["hotel"]["runs"] == 1


@pytest.mark.slow
def test_run_table_runs_trials_through_scaleout(data_root: Path, tmp_path: Path) -> None:
    rows = [row_by_key("complete-inverse"), row_by_key("constant_velocity")]
    done: list[str] = []
    ran = run_table(
        tmp_path,
        rows,
        ["hotel"],
        epochs=1,
        seeds=[0],
        jobs=2,
        root=str(data_root),
        progress=False,
        on_done=lambda spec, card: done.append(spec.key),
    )
    assert [t.key for t in ran] == ["hotel/complete-inverse/seed0", "hotel/constant_velocity"]
    assert sorted(done) == sorted(t.key for t in ran)
    for key in ("hotel-complete-inverse-seed0", "hotel-constant_velocity"):
        assert (tmp_path / key / "card.json").is_file()
    assert run_table(tmp_path, rows, ["hotel"], epochs=1, seeds=[0], root=str(data_root)) == []


def test_resampling_rows_mirror_their_sources() -> None:
    resampling = [row for row in ROWS if row.resamples is not None]
    assert {row.resamples for row in resampling} >= {"complete-inverse", "view-inverse"}
    for row in resampling:
        source = row_by_key(row.resamples or "")
        assert source.resamples is None and source.trained
        assert (row.graph, row.kernel, row.kernel_on, row.seeds) == (
            source.graph,
            source.kernel,
            source.kernel_on,
            source.seeds,
        )
        assert row.key == f"{source.key}-ar1" and not row.train_overrides
    row = row_by_key("complete-inverse-ar1")
    assert [r.key for r in missing_sources([row])] == ["complete-inverse"]
    assert missing_sources([row, row_by_key("complete-inverse")]) == ()
    with pytest.raises(ConfigError, match="tag"):
        TableRow("x", "complete", resamples="complete-inverse")


def test_resampling_run_evaluates_the_source_weights(data_root: Path, tmp_path: Path) -> None:
    committed = Path(__file__).parents[2] / "models" / "hotel-complete-inverse-seed0"
    source = tmp_path / committed.name
    source.mkdir()
    for name in ("weights.pt", "card.json"):
        shutil.copyfile(committed / name, source / name)
    source_card = json.loads((source / "card.json").read_text())
    folder = tmp_path / "hotel-complete-inverse-ar1-seed0"
    rows = [row_by_key("complete-inverse-ar1")]
    ran = run_table(tmp_path, rows, ["hotel"], seeds=[0], retrain=True, root=str(data_root))
    assert [t.key for t in ran] == ["hotel/complete-inverse-ar1/seed0"]  # no source retrained
    card = json.loads((folder / "card.json").read_text())
    assert card["kind"] == "resampled" and card["source"]["run"] == source.name
    rho = card["step_correlation"]["value"]
    assert 0.3 < rho < 0.99 and card["metrics"]["test"]["step_correlation"] == rho
    assert card["step_correlation"]["log_likelihood_gain"]["val"] > 0.05  # nats per residual
    test, before = card["metrics"]["test"], source_card["metrics"]["test"]
    assert test["ade_mean_forecast"] == pytest.approx(before["ade_mean_forecast"], rel=1e-6)
    assert test["ade"]["mean"] != pytest.approx(before["ade"]["mean"], rel=1e-3)
    assert card["best_val_loss"] == source_card["best_val_loss"]
    trials = table_trials(tmp_path, rows, ["hotel"], seeds=[0])
    assert pending_trials(trials, dry_run=True) == []
    results = collect_results(tmp_path, rows)["rows"][0]["per_split"]["hotel"]
    assert results["seeds"]["0"]["step_correlation"] == rho
    card["source"]["weights_sha256"] = "0" * 64  # the source was retrained since
    atomic_write_json(folder / "card.json", card)
    assert [t.key for t in pending_trials(trials, dry_run=True)] == [trials[0].key]
    with pytest.raises(ConfigError, match="run `crowdgeo forecast table --rows complete-inverse`"):
        run_trial("complete-inverse-ar1", "hotel", str(tmp_path / "x"), 1, root=str(data_root))
