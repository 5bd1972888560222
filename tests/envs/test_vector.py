from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv

CONFIG = {"num_humans": 5, "time_limit": 4.0}


def actions(step, n):
    angle = 0.3 * step + np.arange(n)
    return np.stack([np.cos(angle), np.sin(angle)], axis=1).astype(np.float32)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_vector_envs(mode):
    envs = gym.make_vec(
        "CrowdGeo-v0",
        num_envs=2,
        vectorization_mode=mode,
        config={**CONFIG, "forecast": {"name": "constant_velocity"}},
    )
    obs, _ = envs.reset(seed=0)
    assert obs["forecasts"].shape == (2, 10 * 12 * 5)
    for step in range(12):
        obs, reward, _terminated, _truncated, info = envs.step(actions(step, 2))
    assert reward.shape == (2,) and "rewards" in info
    envs.close()


def test_batched_forecasts_equal_one_env_at_a_time():
    """The batched vector env gives the same observations as separate envs with the same seeds."""
    n = 3
    vec = BatchedForecastVectorEnv(n, config=CONFIG)
    singles = [gym.make("CrowdGeo-v0", config=CONFIG).unwrapped for _ in range(n)]
    obs, _ = vec.reset(seed=10)
    single_obs = [env.reset(seed=10 + i)[0] for i, env in enumerate(singles)]
    ended = np.zeros(n, dtype=bool)
    for step in range(15):
        for i in range(n):
            for key in obs:
                np.testing.assert_allclose(obs[key][i], single_obs[i][key], atol=1e-5)
        act = actions(step, n)
        obs, rewards, terminated, truncated, _ = vec.step(act)
        for i, env in enumerate(singles):
            if ended[i]:
                single_obs[i], _ = env.reset()
                assert rewards[i] == 0.0
                continue
            single_obs[i], reward, term, trunc, _ = env.step(act[i])
            assert rewards[i] == pytest.approx(reward, abs=1e-5)
            assert (terminated[i], truncated[i]) == (term, trunc)
        ended = terminated | truncated
    assert vec.observation_space.contains(obs)
    vec.close()


@pytest.mark.parametrize(
    ("local_share", "share_sizes", "forecaster"),
    [(True, None, "constant_velocity"), (False, None, "constant_velocity"), (True, [1, 2], "gnn")],
)
def test_process_vector_env_matches_the_in_process_one(local_share, share_sizes, forecaster):
    """Equal to the last bit, with every share running its autoresets early (prefetched)."""
    from crowdnav_geo.envs.process_vector_env import ProcessBatchedVectorEnv

    config = {**CONFIG, "forecast": {"name": forecaster}}
    local = BatchedForecastVectorEnv(3, config=config)
    remote = ProcessBatchedVectorEnv(
        3, num_workers=2, config=config, local_share=local_share, share_sizes=share_sizes
    )
    assert len(remote._pool.processes) == (1 if local_share else 2)
    assert remote.sizes == (share_sizes or [2, 1])
    try:
        obs_a, _ = local.reset(seed=3)
        obs_b, _ = remote.reset(seed=3)
        for step in range(14):
            for key in obs_a:
                np.testing.assert_array_equal(obs_a[key], obs_b[key])
            act = actions(step, 3)
            obs_a, rew_a, term_a, trunc_a, info_a = local.step(act)
            obs_b, rew_b, term_b, trunc_b, info_b = remote.step(act)
            np.testing.assert_array_equal(rew_a, rew_b)
            np.testing.assert_array_equal(term_a | trunc_a, term_b | trunc_b)
            np.testing.assert_array_equal(info_a["goal_distance"], info_b["goal_distance"])
        assert remote.observation_space.contains(obs_b)
    finally:
        local.close()
        remote.close()


@pytest.mark.parametrize("local_share", [True, False])
def test_process_vector_env_fails_cleanly_and_keeps_serving(local_share):
    from crowdnav_geo.envs.action import InvalidActionError
    from crowdnav_geo.envs.process_vector_env import ProcessBatchedVectorEnv
    from crowdnav_geo.errors import ConfigError

    config = {**CONFIG, "forecast": {"name": "constant_velocity"}}
    with pytest.raises(ConfigError, match="num_humans"):
        ProcessBatchedVectorEnv(2, config={"num_humans": -1}, local_share=local_share)
    remote = ProcessBatchedVectorEnv(2, num_workers=2, config=config, local_share=local_share)
    try:
        remote.reset(seed=0)
        bad = actions(0, 2)
        bad[1, 1] = np.inf
        with pytest.raises(InvalidActionError, match="sub-env 1"):
            remote.step(bad)
        with pytest.raises(ValueError, match="unknown command"):  # raised in a worker
            remote._pool.links[-1].send(("jump", None))
            remote._pool.gather([len(remote._pool.links) - 1])
        obs, *_ = remote.step(actions(0, 2))  # still serving
        assert remote.observation_space.contains(obs)
    finally:
        remote.close()


def test_batched_vector_env_reports_episode_metrics():
    vec = BatchedForecastVectorEnv(2, config={**CONFIG, "time_limit": 1.2})
    vec.reset(seed=0)
    infos = {}
    for step in range(3):
        _, _, terminated, truncated, infos = vec.step(actions(step, 2))
    assert (terminated | truncated).all()
    assert infos["_episode_metrics"].all()
    assert infos["episode_metrics"]["steps"].tolist() == [3, 3]
    vec.close()


def test_share_infos_concatenate_with_missing_keys_filled():
    from crowdnav_geo.envs.process_vector_env import _concat_infos

    first = {"a": np.array([1.0, 2.0]), "_a": np.array([True, True]), "m": {"x": np.array([1, 2])}}
    second = {"b": np.array(["k"], dtype=object), "_b": np.array([True]), "m": {"x": np.array([3])}}
    merged = _concat_infos([first, second], [2, 1])
    assert list(merged) == ["a", "_a", "m", "b", "_b"]
    np.testing.assert_array_equal(merged["a"], [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(merged["_a"], [True, True, False])
    np.testing.assert_array_equal(merged["m"]["x"], [1, 2, 3])
    assert merged["b"].tolist() == [None, None, "k"]
    assert merged["_b"].tolist() == [False, False, True]


def test_process_vector_env_names_a_dead_worker():
    from crowdnav_geo.envs.process_vector_env import ProcessBatchedVectorEnv

    config = {**CONFIG, "forecast": {"name": "constant_velocity"}}
    remote = ProcessBatchedVectorEnv(2, num_workers=2, config=config)
    try:
        remote.reset(seed=0)
        worker = remote._pool.processes[0]
        worker.kill()
        worker.join(timeout=10)
        with pytest.raises(RuntimeError, match="worker for share 1 died"):
            remote.step(actions(0, 2))
    finally:
        remote.close()  # closing after a death does not hang or raise


def _run_prefetching(vec, prefetch, steps=24):
    """Observations, rewards and infos of ``steps`` steps, prefetching autoresets if asked."""
    out = [vec.reset(seed=5)]
    for step in range(steps):
        out.append(vec.step(actions(step, vec.num_envs)))
        if prefetch:
            vec.prefetch_resets()
    return out


def _until_an_episode_ends(vec):
    """Reset ``vec`` with seed 1 and step it until a sub-env's episode has ended."""
    vec.reset(seed=1)
    step = 0
    while not vec._autoreset.any():
        vec.step(actions(step, vec.num_envs))
        step += 1
    return vec


def _assert_same(a, b):
    assert type(a) is type(b)
    if isinstance(a, dict):
        assert list(a) == list(b)
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b


def test_prefetched_autoresets_give_the_same_steps():
    """Resets run early (gnn forecasts of the resetting sub-envs alone) change nothing."""
    plain = BatchedForecastVectorEnv(3, config=CONFIG)
    early = BatchedForecastVectorEnv(3, config=CONFIG)
    a, b = _run_prefetching(plain, False), _run_prefetching(early, True)
    assert any(step[2].any() or step[3].any() for step in a[1:])  # episodes did end
    _assert_same(a, b)
    plain.close()
    early.close()


def test_reset_after_a_prefetch_restores_the_random_generators():
    plain = BatchedForecastVectorEnv(2, config=CONFIG)
    early = BatchedForecastVectorEnv(2, config=CONFIG)
    for vec in (plain, early):
        _until_an_episode_ends(vec)
    early.prefetch_resets()
    assert early._prefetched
    _assert_same(plain.reset(), early.reset())  # no seed: each generator goes on as before
    assert not early._prefetched
    _assert_same(plain.step(actions(0, 2)), early.step(actions(0, 2)))
    plain.close()
    early.close()


def test_a_failed_prefetch_raises_at_the_next_step(monkeypatch):
    vec = _until_an_episode_ends(BatchedForecastVectorEnv(2, config=CONFIG))
    ended = int(np.flatnonzero(vec._autoreset)[0])

    def fail():
        raise RuntimeError("scene cannot be spawned")

    monkeypatch.setattr(vec.envs[ended], "_begin_episode", fail)
    vec.prefetch_resets()  # keeps the error
    with pytest.raises(RuntimeError, match="scene cannot be spawned"):
        vec.step(actions(0, 2))
    vec.close()


def test_no_prefetch_where_a_smaller_batch_could_round_otherwise(monkeypatch):
    """Above the compiled network's slot limit the torch network runs: resets stay in the step."""
    from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster

    vec = _until_an_episode_ends(BatchedForecastVectorEnv(2, config=CONFIG))
    monkeypatch.setattr(GNNForecaster, "compiled_max_slots", 0)
    vec.prefetch_resets()
    assert not vec._prefetched
    monkeypatch.undo()
    vec.prefetch_resets()
    assert vec._prefetched
    vec.close()
