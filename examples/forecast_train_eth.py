"""Train Social-STGCNN with the paper's 'view' graph on the eth split and evaluate it.

Run: CROWDGEO_DATA=/path/to/eth_ucy python examples/forecast_train_eth.py --epochs 250
(the default of 20 epochs takes well under a minute).
"""

from __future__ import annotations

import argparse

from crowdnav_geo.forecast.datasets import split_windows
from crowdnav_geo.forecast.evaluate import evaluate
from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster
from crowdnav_geo.forecast.graphs import GraphConfig
from crowdnav_geo.forecast.train import TrainConfig, train
from crowdnav_geo.scripting import run_script, script_parser


def build_parser() -> argparse.ArgumentParser:
    """The script's options (it writes no file)."""
    parser = script_parser(__doc__)
    parser.add_argument("--epochs", type=int, default=20, help="training epochs")
    parser.add_argument("--graph", default="view", help="graph of the spatial edges")
    return parser


def main() -> None:
    args = build_parser().parse_args()
    config = TrainConfig(scene="eth", epochs=args.epochs, graph=GraphConfig(graph=args.graph))
    result = train(config, split_windows("eth", "train"), split_windows("eth", "val"))
    metrics = evaluate(
        GNNForecaster.from_model(result.model, config.graph), split_windows("eth", "test")
    )
    print(f"eth best-of-20 ADE {metrics['ade']['mean']:.3f} FDE {metrics['fde']['mean']:.3f}")


if __name__ == "__main__":
    run_script(main)
