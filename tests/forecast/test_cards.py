"""Every committed forecaster card has the metrics schema, and the weights it names load."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from crowdnav_geo.data.fetch import file_sha256
from crowdnav_geo.forecast.checkpoint import read_weights

REPO = Path(__file__).resolve().parents[2]
DEPLOY_CARD = REPO / "crowdnav_geo" / "resources" / "forecast" / "deploy" / "card.json"
CARDS = [*sorted((REPO / "models").glob("*/card.json")), DEPLOY_CARD]


def check_metrics(metrics: dict) -> None:
    for key in ("ade", "fde"):
        assert set(metrics[key]) >= {"mean", "std", "per_seed"}
        assert 0 < metrics[key]["mean"] < 10
    for key in ("ade_mean_forecast", "fde_mean_forecast"):
        assert 0 < metrics[key] < 10
    assert metrics["num_samples"] == 20 and metrics["pedestrian_windows"] > 0


@pytest.mark.parametrize("card_path", CARDS, ids=lambda p: p.parent.name)
def test_card(card_path: Path) -> None:
    card = json.loads(card_path.read_text())
    assert card["schema"] == 1 and card["command"] and "versions" in card
    assert "torch" in card["versions"]
    for split_metrics in card["metrics"].values():
        if "ade" in split_metrics:
            check_metrics(split_metrics)
        else:  # {"eth": {...}, ...}
            for metrics in split_metrics.values():
                check_metrics(metrics)
    if card["kind"] == "forecaster":
        assert card["seed"] is not None and card["config"]["epochs"] >= 1
        model, graph = read_weights(card_path.parent / card["weights"])
        assert graph.graph == card["config"]["graph"]["graph"]
        assert sum(p.numel() for p in model.parameters()) == card["parameters"] == 6254
    elif card["kind"] == "resampled":  # another run's weights, sampled with correlated steps
        weights = card_path.parents[1] / card["source"]["run"] / "weights.pt"
        assert file_sha256(weights) == card["source"]["weights_sha256"]
        rho = card["step_correlation"]["value"]
        assert -1 <= rho <= 1 and card["metrics"]["test"]["step_correlation"] == rho
    else:
        assert card["kind"] == "baseline" and "test" in card["metrics"]
