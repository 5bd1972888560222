"""Forecast three walkers with the shipped GNN weights and draw sampled futures.

Run: python examples/forecast_quickstart.py (a few seconds; it takes no options and writes no file).
"""

from __future__ import annotations

import numpy as np
import torch

from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.scripting import run_script, script_parser


def main() -> None:
    script_parser(__doc__).parse_args()
    torch.set_num_threads(1)
    steps = np.arange(8, dtype=np.float32)[:, None, None]  # 8 frames, 0.4 s apart
    starts = np.array([[0.0, 0.0], [4.0, 1.0], [2.0, -3.0]], dtype=np.float32)
    velocities = np.array([[0.5, 0.0], [-0.45, 0.0], [0.0, 0.5]], dtype=np.float32)  # m / frame
    history = starts + steps * velocities  # [8, N=3, 2] absolute positions [m]
    for name in ("constant_velocity", "gnn"):
        forecast = make_forecaster(name).predict(history)
        print(f"{name}: final predicted positions [m]\n{forecast.mean[-1].round(2)}")
        print(f"  final std x/y [m]\n{forecast.sigma[-1].round(2)}")
    samples = make_forecaster("gnn").predict(history).sample(20, np.random.default_rng(0))
    print(f"20 sampled futures: {samples.shape} (samples, 12 steps, pedestrians, xy)")


if __name__ == "__main__":
    run_script(main)
