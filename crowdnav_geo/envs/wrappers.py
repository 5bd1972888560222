"""Wrappers around :class:`~crowdnav_geo.envs.crowd_env.CrowdGeoEnv`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class FlattenCrowdObservation(gym.ObservationWrapper[np.ndarray, Any, dict[str, np.ndarray]]):
    """Concatenate the Dict observation into one float32 vector for MLP policies.

    The keys are concatenated in the order of the wrapped space (``robot``, ``humans``,
    ``human_mask``, ``forecasts``, ``forecast_mask`` for the ``crowd`` type), each flattened in C
    order; :attr:`slices` maps each key to its slice of the vector.
    """

    def __init__(self, env: gym.Env[dict[str, np.ndarray], Any]) -> None:
        super().__init__(env)
        source = env.observation_space
        if not isinstance(source, spaces.Dict):
            raise TypeError("FlattenCrowdObservation expects a Dict observation space")
        lows, highs = [], []
        self.slices: dict[str, slice] = {}
        start = 0
        for key, box in source.spaces.items():
            if not isinstance(box, spaces.Box):
                raise TypeError(f"observation key {key!r} is not a Box")
            size = int(np.prod(box.shape))
            self.slices[key] = slice(start, start + size)
            start += size
            lows.append(box.low.ravel())
            highs.append(box.high.ravel())
        self._keys: list[str] = list(self.slices)
        self.observation_space = spaces.Box(
            np.concatenate(lows).astype(np.float32),
            np.concatenate(highs).astype(np.float32),
            dtype=np.float32,
        )

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """``float32 [D]``: the keys' values, flattened and concatenated."""
        return np.concatenate([observation[key].ravel() for key in self._keys]).astype(
            np.float32, copy=False
        )
