"""Pedestrian trajectory forecasting: geometric graphs, the Social-STGCNN network and baselines.

Import is cheap (numpy only): torch is imported when a GNN forecaster is built or the training /
evaluation modules are used.

Example:
    >>> import numpy as np
    >>> from crowdnav_geo.forecast import make_forecaster
    >>> history = np.cumsum(np.full((8, 3, 2), 0.4, dtype=np.float32), axis=0)  # [8, N, 2] m
    >>> make_forecaster("constant_velocity").predict(history).mean.shape
    (12, 3, 2)
"""

from crowdnav_geo.forecast.base import (
    OBS_FRAMES,
    PRED_FRAMES,
    Forecast,
    Forecaster,
    available_forecasters,
    make_forecaster,
    register_forecaster,
)

__all__ = [
    "OBS_FRAMES",
    "PRED_FRAMES",
    "Forecast",
    "Forecaster",
    "available_forecasters",
    "make_forecaster",
    "register_forecaster",
]
