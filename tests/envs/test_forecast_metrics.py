"""Forecast ADE/FDE in info equals an independent computation from the logged trajectories."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401


def independent_ade_fde(forecasts, truth, present):
    """forecasts: list of (frame, mean [12, H, 2], mask [H]); truth/present indexed by frame."""
    ade, fde = [], []
    last = len(truth) - 1
    for frame, mean, mask in forecasts:
        if frame + 12 > last:
            continue
        for h in range(mean.shape[1]):
            future_present = all(present[frame + k][h] for k in range(1, 13))
            if not (mask[h] and future_present):
                continue
            errors = [np.linalg.norm(mean[k - 1, h] - truth[frame + k][h]) for k in range(1, 13)]
            ade.append(np.mean(errors))
            fde.append(errors[-1])
    return float(np.mean(ade)), float(np.mean(fde)), len(ade)


@pytest.mark.parametrize("forecaster", ["gnn", "constant_velocity"])
def test_forecast_ade_fde_in_info(forecaster):
    env = gym.make(
        "CrowdGeo-v0",
        config={"forecast": {"name": forecaster}, "num_humans": 6, "time_limit": 12.0},
    )
    env.reset(seed=5)
    unwrapped = env.unwrapped
    truth = [unwrapped.state.human_positions.copy()]
    present = [unwrapped.state.human_present.copy()]
    fc = unwrapped.forecast
    forecasts = [(0, fc.mean.copy(), fc.mask.copy())]
    info = {}
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        truth.append(unwrapped.state.human_positions.copy())
        present.append(unwrapped.state.human_present.copy())
        fc = unwrapped.forecast
        forecasts.append((len(truth) - 1, fc.mean.copy(), fc.mask.copy()))
        if terminated or truncated:
            break
    ade, fde, pairs = independent_ade_fde(forecasts, truth, present)
    summary = info["episode_metrics"]
    assert pairs > 30  # pedestrians leaving the scene within 12 frames are not scored
    assert summary["forecast_pairs_scored"] == pairs
    assert summary["forecast_ade"] == pytest.approx(ade, rel=1e-9)
    assert summary["forecast_fde"] == pytest.approx(fde, rel=1e-9)
    assert info["forecast_ade"] == pytest.approx(ade, rel=1e-9)
    assert 0.0 < ade < fde
    env.close()


def test_best_of_k_is_no_worse_than_the_mean():
    env = gym.make(
        "CrowdGeo-v0",
        config={"forecast": {"name": "gnn", "num_samples": 20}, "num_humans": 6, "time_limit": 8},
    )
    env.reset(seed=2)
    info = {}
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        done = terminated or truncated
    summary = info["episode_metrics"]
    assert summary["forecast_pairs_scored"] > 0
    assert summary["forecast_min_ade"] <= summary["forecast_ade"] * 1.05
    assert summary["forecast_min_fde"] <= summary["forecast_fde"] * 1.05
    env.close()


def _logged_episode(env, seed: int):
    """Run one standing-robot episode; log truth, forecasts and frames of history seen."""
    env.reset(seed=seed)
    unwrapped = env.unwrapped
    truth, present, forecasts, seen = [], [], [], []
    info: dict = {}
    while True:
        truth.append(unwrapped.state.human_positions.copy())
        present.append(unwrapped.state.human_present.copy())
        fc = unwrapped.forecast
        forecasts.append((len(truth) - 1, fc.mean.copy(), fc.mask.copy()))
        seen.append(unwrapped.sim.history.last(8)[1].sum(axis=0))
        if info:
            return truth, present, forecasts, seen, info["episode_metrics"]
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        if not (terminated or truncated):
            info = {}


def test_split_by_frames_seen_matches_an_independent_computation(data_root):
    from crowdnav_geo.envs.metrics import aggregate_episodes, split_by_frames_seen

    env = gym.make("CrowdGeo-Replay-v0", config={"forecast": {"name": "linear"}})
    summaries, checked = [], 0
    for seed in (1, 6):  # episodes in which pedestrians enter (and so have short histories)
        truth, present, forecasts, seen, summary = _logged_episode(env, seed)
        summaries.append(summary)
        pairs_by_k = summary["forecast_pairs_by_frames_seen"]
        assert len(pairs_by_k) == 8 and sum(pairs_by_k) == summary["forecast_pairs_scored"]
        for k in range(1, 9):
            if not pairs_by_k[k - 1]:
                continue
            only_k = [
                (f, m, mask & (s == k)) for (f, m, mask), s in zip(forecasts, seen, strict=True)
            ]
            ade, fde, pairs = independent_ade_fde(only_k, truth, present)
            assert pairs_by_k[k - 1] == pairs
            assert summary["forecast_ade_by_frames_seen"][k - 1] == pytest.approx(ade, rel=1e-9)
            assert summary["forecast_fde_by_frames_seen"][k - 1] == pytest.approx(fde, rel=1e-9)
            checked += k < 8
    env.close()
    assert checked >= 4  # short histories were scored
    split = split_by_frames_seen(summaries)
    pooled = aggregate_episodes(summaries)
    assert split[0]["pairs"] == pooled["forecast_pairs_scored"]
    assert split[0]["ade"] == pytest.approx(pooled["forecast_ade"], rel=1e-9)
    assert split[0]["fde"] == pytest.approx(pooled["forecast_fde"], rel=1e-9)
    assert sum(split[k]["pairs"] for k in range(1, 9)) == split[0]["pairs"]
    # with 1 frame seen, linear forecasts a standing pedestrian: worse than with 8
    assert split[1]["ade"] > split[8]["ade"]
