"""The one-pass info batching gives exactly what Gymnasium's per-env ``_add_info`` gives."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv
from crowdnav_geo.envs.vector_infos import batch_infos


def gymnasium_fold(vector_env: Any, infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Gymnasium's own batching: ``_add_info`` for sub-env 0, 1, ..."""
    batched: dict[str, Any] = {}
    for i, info in enumerate(infos):
        batched = vector_env._add_info(batched, info, i)
    return batched


def assert_same(ours: dict[str, Any], theirs: dict[str, Any], where: str = "info") -> None:
    assert list(ours) == list(theirs), where  # same keys, same order
    for key, value in theirs.items():
        mine = ours[key]
        if isinstance(value, dict):
            assert isinstance(mine, dict), f"{where}[{key}]"
            assert_same(mine, value, f"{where}[{key}]")
            continue
        if not isinstance(value, np.ndarray):  # what Gymnasium makes of odd infos
            assert type(mine) is type(value) and repr(mine) == repr(value), f"{where}[{key}]"
            continue
        assert mine.dtype == value.dtype and mine.shape == value.shape, f"{where}[{key}]"
        if value.dtype == object:
            assert mine.tolist() == value.tolist(), f"{where}[{key}]"
        else:
            np.testing.assert_array_equal(mine, value, err_msg=f"{where}[{key}]")


class _Four:
    num_envs = 4
    _add_info = gym.vector.VectorEnv._add_info


def test_mixed_and_missing_keys_match_gymnasium():
    infos = [
        {"a": 1.5, "n": 3, "flag": True, "s": "x", "v": np.arange(3.0), "d": {"p": 1.0}},
        {"a": 2.0, "flag": False, "d": {"p": 2.0, "q": None}, "late": np.float32(0.5)},
        {},
        {"a": 7, "n": 2.9, "s": None, "v": np.ones(3), "d": {"q": "z"}, "late": np.float32(1)},
    ]
    assert_same(batch_infos(infos, None), gymnasium_fold(_Four(), infos))  # type: ignore[arg-type]


def test_same_keys_in_every_info_match_gymnasium():
    """The common case (every sub-env, same keys, same order) with every kind of value."""
    infos = [
        {
            "f": 0.5 * k,
            "mixed": [1, 2.5, 3, True][k],  # typed by sub-env 0's int, as Gymnasium types it
            "n": k,
            "flag": k % 2 == 0,
            "f32": np.float32(k),
            "b": np.bool_(k > 1),
            "s": "abcd"[k],
            "v": np.full(3, float(k)),
            "d": {"p": float(k), "q": {"r": k}},
        }
        for k in range(4)
    ]
    assert_same(batch_infos(infos, None), gymnasium_fold(_Four(), infos))  # type: ignore[arg-type]


def test_unusual_infos_fall_back_to_gymnasium():
    infos = [{"_private": 1}, {"x": {"nested": 1}}, {"x": 3}, {"final_obs": {"a": 1}}]
    fold = gymnasium_fold(_Four(), infos)
    calls = []

    def add_info(vector_infos, info, i):
        calls.append(i)
        return _Four()._add_info(vector_infos, info, i)

    assert_same(batch_infos(infos, add_info), fold)
    assert calls == [0, 1, 2, 3]


def test_vector_env_infos_match_gymnasium_over_episode_ends():
    """Real step and reset infos (episode ends, autoresets, forecast metrics) of 3 sub-envs."""
    config = {"num_humans": 5, "time_limit": 2.0, "forecast": {"name": "constant_velocity"}}
    vec = BatchedForecastVectorEnv(3, config=config)
    singles = [gym.make("CrowdGeo-v0", config=config).unwrapped for _ in range(3)]
    infos = [env.reset(seed=5 + i)[1] for i, env in enumerate(singles)]
    assert_same(vec.reset(seed=5)[1], gymnasium_fold(vec, infos))
    done = [False] * 3
    ended = 0
    for step in range(14):
        action = np.full((3, 2), 0.2 * (step % 3), dtype=np.float32)
        infos = []
        for i, env in enumerate(singles):
            if done[i]:
                infos.append(env.reset()[1])
                done[i] = False
                continue
            _, _, terminated, truncated, info = env.step(action[i])
            done[i] = terminated or truncated
            ended += int(done[i])
            infos.append(info)
        _, _, _, _, batched = vec.step(action)
        assert_same(batched, gymnasium_fold(vec, infos), f"step {step}")
    assert ended >= 3  # episodes ended and autoreset within the run
