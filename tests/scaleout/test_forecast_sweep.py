"""A tiny forecaster table (2 epochs, 2 splits, 2 graphs) on Ray and on local processes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from crowdnav_geo.forecast.table import render_table, row_by_key, run_table

ROWS = (row_by_key("complete-inverse"), row_by_key("view-inverse"))
SPLITS = ("eth", "hotel")


def sweep(models: Path, backend: str, data_root: Path) -> dict:
    run_table(
        models,
        ROWS,
        SPLITS,
        epochs=2,
        seeds=[0],
        jobs=2,
        backend=backend,
        root=data_root,
        progress=False,
    )
    return render_table(models, models / "table.md", ROWS, epochs=2)


def cards(models: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sorted(models.glob("*/card.json"))}


def without_timings(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if "seconds" not in k}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def test_tiny_table_on_ray_equals_local(tmp_path: Path, local_ray: None, data_root: Path) -> None:
    on_ray = sweep(tmp_path / "ray", "ray", data_root)
    on_local = sweep(tmp_path / "local", "local", data_root)
    ray_cards, local_cards = cards(tmp_path / "ray"), cards(tmp_path / "local")
    assert sorted(ray_cards) == [
        "eth-complete-inverse-seed0",
        "eth-view-inverse-seed0",
        "hotel-complete-inverse-seed0",
        "hotel-view-inverse-seed0",
    ]
    assert sorted(local_cards) == sorted(ray_cards)
    for name, card in ray_cards.items():
        assert card["epochs_run"] == 2
        assert card["metrics"]["test"] == local_cards[name]["metrics"]["test"], name
        assert card["best_val_loss"] == local_cards[name]["best_val_loss"], name
    # the results gather into the same table files, with the same numbers (timings aside)
    assert without_timings(on_ray) == without_timings(on_local)
    per_split = on_ray["rows"][0]["per_split"]
    assert sorted(per_split) == list(SPLITS)
    assert (tmp_path / "ray" / "table.md").is_file()
    assert (tmp_path / "ray" / "table.json").is_file()
