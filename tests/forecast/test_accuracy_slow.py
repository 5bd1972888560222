"""Full 250-epoch training on eth lands near the reference (slow: run with -m slow)."""

from __future__ import annotations

from pathlib import Path

import pytest

from crowdnav_geo.forecast.datasets import split_windows
from crowdnav_geo.forecast.evaluate import evaluate
from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster
from crowdnav_geo.forecast.train import TrainConfig, train


@pytest.mark.slow
def test_eth_social_stgcnn_near_reference(data_root: Path) -> None:
    config = TrainConfig(scene="eth")
    result = train(
        config,
        split_windows("eth", "train", data_root),
        split_windows("eth", "val", data_root),
        progress=False,
    )
    metrics = evaluate(
        GNNForecaster.from_model(result.model, config.graph),
        split_windows("eth", "test", data_root),
    )
    # Reference checkpoint measured on our hardware: 0.73/1.20 (PAPER.md); ours: 0.69/1.19.
    assert abs(metrics["ade"]["mean"] - 0.73) <= 0.06
    assert abs(metrics["fde"]["mean"] - 1.20) <= 0.08
