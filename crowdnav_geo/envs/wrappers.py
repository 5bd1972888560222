"""Wrappers around :class:`~crowdnav_geo.envs.crowd_env.CrowdGeoEnv`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class DictFlattener:
    """Concatenate a ``Dict`` of ``Box`` observations into one float32 vector.

    The keys are concatenated in the order of the space, each flattened in C order; :attr:`slices`
    maps each key to its slice of the vector. Used by :class:`FlattenCrowdObservation` and by the
    parallel env's ``flat_observation`` option.

    Args:
        source: A ``Dict`` space whose every value is a ``Box``.

    Raises:
        TypeError: ``source`` is not a Dict of Boxes.
    """

    def __init__(self, source: spaces.Space[Any]) -> None:
        if not isinstance(source, spaces.Dict):
            raise TypeError("flattening expects a Dict observation space")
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
        self.keys: list[str] = list(self.slices)
        self.space = spaces.Box(
            np.concatenate(lows).astype(np.float32),
            np.concatenate(highs).astype(np.float32),
            dtype=np.float32,
        )

    def __call__(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """``float32 [D]``: the keys' values, flattened and concatenated."""
        return np.concatenate([observation[key].ravel() for key in self.keys]).astype(
            np.float32, copy=False
        )


class FlattenCrowdObservation(gym.ObservationWrapper[np.ndarray, Any, dict[str, np.ndarray]]):
    """Concatenate the Dict observation into one float32 vector for MLP policies.

    The keys are concatenated in the order of the wrapped space (``robot``, ``humans``,
    ``human_mask``, ``forecasts``, ``forecast_mask`` for the ``crowd`` type), each flattened in C
    order; :attr:`slices` maps each key to its slice of the vector. The multi-robot
    :class:`~crowdnav_geo.envs.multi_robot_env.CrowdGeoParallelEnv` offers the same vector with
    ``flat_observation=True``.
    """

    def __init__(self, env: gym.Env[dict[str, np.ndarray], Any]) -> None:
        super().__init__(env)
        try:
            self._flatten = DictFlattener(env.observation_space)
        except TypeError as error:
            raise TypeError(f"FlattenCrowdObservation: {error}") from None
        self.slices = self._flatten.slices
        self.observation_space = self._flatten.space

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """``float32 [D]``: the keys' values, flattened and concatenated."""
        return self._flatten(observation)
