from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.errors import DatasetNotFoundError


def test_replay_without_data_says_how_to_fetch_it(tmp_path):
    env = gym.make("CrowdGeo-Replay-v0", config={"crowd": {"replay": {"data_root": str(tmp_path)}}})
    with pytest.raises(DatasetNotFoundError, match="crowdgeo data fetch"):
        env.reset(seed=0)


def test_replay_oracle_follows_the_recording(data_root):
    config = {"forecast": {"name": "oracle"}, "crowd": {"replay": {"data_root": str(data_root)}}}
    env = gym.make("CrowdGeo-Replay-v0", config=config)
    env.reset(seed=4)
    unwrapped = env.unwrapped
    predicted = unwrapped.forecast.mean.copy()
    mask = unwrapped.forecast.mask.copy()
    actual, present = [], []
    for _ in range(12):
        _, _, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
        actual.append(unwrapped.state.human_positions.copy())
        present.append(unwrapped.state.human_present.copy())
        if terminated or truncated:
            break
    n = len(actual)
    keep = mask & np.stack(present).all(axis=0)  # replayed (kinematic) pedestrians, still there
    assert keep.any()
    np.testing.assert_allclose(predicted[:n, keep], np.stack(actual)[:, keep], atol=1e-6)
    env.close()
