"""Forecasters see real histories in the environments: burn-in, recorded past, history fills."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs.config import make_env_config
from crowdnav_geo.envs.forecasting import current_presence, fill_history
from crowdnav_geo.envs.metrics import frames_seen, frames_seen_table, split_by_frames_seen
from crowdnav_geo.errors import ConfigError

FAST = {"forecast": {"name": "constant_velocity"}}


@pytest.mark.parametrize("env_id", ["CrowdGeo-v0", "CrowdGeo-Corridor-v0", "CrowdGeo-Doorway-v0"])
def test_simulated_episodes_start_with_8_walked_frames(env_id):
    env = gym.make(env_id, config=FAST)
    _, info = env.reset(seed=4)
    assert info["time"] == 0.0
    unwrapped = env.unwrapped
    positions, present = unwrapped.sim.history.last(8)
    walked = present.all(axis=0)  # (open scenes: a few may have left and re-entered)
    assert walked.mean() >= 0.75
    steps = np.linalg.norm(positions[-1, walked] - positions[-2, walked], axis=-1)
    assert np.median(steps) > 0.15  # [m per 0.4 s] walking, not a standing start
    # the forecast is made from the walked history, so constant velocity moves people
    fc = unwrapped.forecast
    assert fc.mask[walked].all()
    moved = np.linalg.norm(fc.mean[-1, walked] - positions[-1, walked], axis=-1)
    assert np.median(moved) > 1.0  # [m] in 4.8 s
    _, _, _, _, info = env.step(np.zeros(2, np.float32))
    assert info["time"] == pytest.approx(0.4)
    assert not info["collision"]
    env.close()


def test_burn_in_is_an_env_crowd_key_and_zero_restores_the_cold_start():
    env = gym.make("CrowdGeo-v0", config={**FAST, "crowd": {"burn_in": 0.0}})
    env.reset(seed=4)
    _, present = env.unwrapped.sim.history.last(8)
    assert present[-1].all() and not present[:-1].any()
    with pytest.raises(ConfigError, match="burn_in"):
        env.reset(options={"config": {"crowd": {"burn_in": -1.0}}})
    env.close()


def test_same_seed_same_episode_with_burn_in():
    def run() -> list[np.ndarray]:
        env = gym.make("CrowdGeo-v0", config={**FAST, "num_humans": 12})
        obs, _ = env.reset(seed=11)
        out = [obs["humans"], obs["forecasts"]]
        for _ in range(5):
            obs, *_ = env.step(np.array([0.5, 0.5], np.float32))
            out += [obs["humans"], obs["forecasts"]]
        env.close()
        return out

    for a, b in zip(run(), run(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_replay_env_first_forecast_sees_the_recorded_past(data_root):
    env = gym.make("CrowdGeo-Replay-v0", config=FAST)
    env.reset(seed=2)
    _, present = env.unwrapped.sim.history.last(8)
    now = present[-1]
    assert now.any() and (present[:, now].sum(axis=0) == 8).any()
    env.close()


def test_extrapolate_is_the_default_fill_and_fills_are_checked():
    assert make_env_config().forecast.history_fill == "extrapolate"
    with pytest.raises(ConfigError, match="history_fill"):
        make_env_config("circle_crossing", {"forecast": {"history_fill": "zeros"}})
    with pytest.raises(ConfigError, match="history_fill"):
        fill_history(np.zeros((8, 1, 2)), np.ones((8, 1), bool), mode="zeros")


def test_extrapolate_mean_uses_the_mean_observed_velocity():
    positions = np.zeros((8, 2, 2))
    present = np.zeros((8, 2), bool)
    positions[4:, 0, 0] = [0.0, 1.0, 1.5, 3.0]  # first step 1 m, mean 1 m per frame
    positions[4:, 1, 0] = [0.0, 0.2, 1.0, 1.5]  # first step 0.2 m, mean 0.5 m
    present[4:] = True
    first, _ = fill_history(positions, present, mode="extrapolate")
    mean, _ = fill_history(positions, present, mode="extrapolate_mean")
    np.testing.assert_allclose(first[:4, :, 0], [[-4, -0.8], [-3, -0.6], [-2, -0.4], [-1, -0.2]])
    np.testing.assert_allclose(mean[:4, :, 0], [[-4, -2], [-3, -1.5], [-2, -1], [-1, -0.5]])
    np.testing.assert_array_equal(mean[4:], positions[4:])
    one = present.copy()
    one[:7] = False  # one frame seen: every fill repeats it
    for mode in ("repeat", "extrapolate", "extrapolate_mean"):
        filled, _ = fill_history(positions, one, mode=mode)
        np.testing.assert_array_equal(filled[:, 0], np.tile(positions[7, 0], (8, 1)))


def test_split_table_shows_every_frames_seen_column():
    present = np.zeros((8, 3), bool)
    present[5:, 0] = True
    present[:, 1] = True
    assert frames_seen(present).tolist() == [3, 8, 0]
    episode = {
        "forecast_pairs_by_frames_seen": [1, 0, 2, 0, 0, 0, 0, 1],
        "forecast_ade_by_frames_seen": [3.0, None, 1.0, None, None, None, None, 0.5],
        "forecast_fde_by_frames_seen": [6.0, None, 2.0, None, None, None, None, 1.0],
    }
    split = split_by_frames_seen([episode, episode])
    assert split[3] == {"pairs": 4.0, "ade": 1.0, "fde": 2.0}
    assert split[0]["ade"] == pytest.approx((3.0 + 2.0 + 0.5) / 4)
    assert np.isnan(split[2]["ade"])
    table = frames_seen_table({"cv": split})
    assert "| cv | 3.000 / 6.000 | n/a | 1.000 / 2.000 |" in table
    assert "| pairs | 2 (25.0 %) |" in table


def test_frames_seen_counts_the_frames_after_the_last_absence():
    rng = np.random.default_rng(4)
    for _ in range(300):
        present = rng.random((8, 12)) < rng.uniform(0.3, 1.0)
        expected = current_presence(present).sum(axis=0)
        seen = frames_seen(present)
        assert seen.dtype == expected.dtype
        np.testing.assert_array_equal(seen, expected)
    everyone = np.ones((8, 4), bool)
    assert frames_seen(everyone).tolist() == [8, 8, 8, 8]
    assert frames_seen(np.zeros((8, 0), bool)).shape == (0,)
