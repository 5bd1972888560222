"""The SB3 process-worker VecEnv gives what the in-process batched one gives; clean failures."""

from __future__ import annotations

import numpy as np
import pytest

from crowdnav_geo.envs.sb3_subproc_vec_env import BatchedForecastSubprocVecEnv
from crowdnav_geo.envs.sb3_vec_env import BatchedForecastDummyVecEnv
from crowdnav_geo.errors import ConfigError

CONFIG = {"num_humans": 4, "time_limit": 3.0, "forecast": {"name": "constant_velocity"}}


@pytest.mark.parametrize(
    ("local_share", "share_sizes", "sizes"),
    [(True, None, [2, 1]), (False, None, [2, 1]), (True, [1, 2], [1, 2])],
)
def test_workers_give_the_same_rollouts_as_one_process(local_share, share_sizes, sizes):
    local = BatchedForecastDummyVecEnv(3, config=CONFIG)
    remote = BatchedForecastSubprocVecEnv(
        3, num_workers=2, config=CONFIG, local_share=local_share, share_sizes=share_sizes
    )
    try:
        assert remote.sizes == sizes
        local.seed(7)
        remote.seed(7)
        obs_a, obs_b = local.reset(), remote.reset()
        rng = np.random.default_rng(0)
        ended = 0
        for _ in range(14):
            for key in obs_a:
                np.testing.assert_array_equal(obs_a[key], obs_b[key])
            act = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
            obs_a, rew_a, done_a, info_a = local.step(act)
            obs_b, rew_b, done_b, info_b = remote.step(act)
            np.testing.assert_array_equal(rew_a, rew_b)
            np.testing.assert_array_equal(done_a, done_b)
            for i in np.flatnonzero(done_a):
                ended += 1
                for key in info_a[i]["terminal_observation"]:
                    np.testing.assert_array_equal(
                        info_a[i]["terminal_observation"][key],
                        info_b[i]["terminal_observation"][key],
                    )
                assert info_a[i]["is_success"] == info_b[i]["is_success"]
            assert [info["goal_distance"] for info in info_a] == [
                info["goal_distance"] for info in info_b
            ]
        assert ended >= 3  # 3 s episodes: every sub-env reset at least once
        assert remote.observation_space.contains({k: v[0] for k, v in obs_b.items()})
    finally:
        local.close()
        remote.close()


def test_attribute_calls_reach_the_right_sub_envs():
    remote = BatchedForecastSubprocVecEnv(3, num_workers=2, config=CONFIG)
    try:
        assert remote.get_attr("spec", indices=[2])[0].id == "CrowdGeo-v0"
        remote.set_attr("label", "x", indices=[0, 2])
        assert remote.get_attr("label", indices=[0, 2]) == ["x", "x"]
        assert remote.env_method("get_wrapper_attr", "label", indices=2) == ["x"]
        assert remote.env_is_wrapped(BatchedForecastDummyVecEnv, indices=[1]) == [False]
        remote.set_attr("label", "y", indices=[1])
        assert remote.get_attr("label", indices=[2, 1, 0]) == ["x", "y", "x"]  # as asked
        with pytest.raises(AttributeError, match="no_such_attribute"):
            remote.get_attr("no_such_attribute")
        remote.seed(1)
        remote.reset()  # the workers still serve after a failed call
        with pytest.raises(IndexError, match="outside"):
            remote.get_attr("spec", indices=[3])
    finally:
        remote.close()
    remote.close()  # a second close does nothing


def test_frames_come_from_every_worker():
    remote = BatchedForecastSubprocVecEnv(2, num_workers=2, config=CONFIG)
    try:
        remote.seed(0)
        remote.reset()
        assert remote.get_images() == [None, None]  # no render mode
    finally:
        remote.close()
    local = BatchedForecastDummyVecEnv(2, config=CONFIG, render_mode="rgb_array")
    remote = BatchedForecastSubprocVecEnv(2, num_workers=2, config=CONFIG, render_mode="rgb_array")
    try:
        for venv in (local, remote):
            venv.seed(4)
            venv.reset()
        frames, expected = remote.get_images(), local.get_images()
        assert len(frames) == 2 and frames[0] is not None and frames[0].ndim == 3
        for frame, reference in zip(frames, expected, strict=True):
            np.testing.assert_array_equal(frame, reference)
    finally:
        local.close()
        remote.close()


def test_bad_arguments_and_configs_fail_with_clear_errors():
    with pytest.raises(ValueError, match="num_workers"):
        BatchedForecastSubprocVecEnv(2, num_workers=3)
    with pytest.raises(ConfigError, match="num_humans"):
        BatchedForecastSubprocVecEnv(2, num_workers=2, config={"num_humans": -1})
    with pytest.raises(ConfigError, match="num_humans"):
        BatchedForecastSubprocVecEnv(2, num_workers=2, config={"num_humans": -1}, local_share=False)
    with pytest.raises(ValueError, match="spin_s"):
        BatchedForecastSubprocVecEnv(2, num_workers=2, spin_s=-1.0)
    for bad in ([2, 2], [3, 0], [3]):
        with pytest.raises(ValueError, match="share_sizes"):
            BatchedForecastSubprocVecEnv(3, num_workers=2, share_sizes=bad)


def test_a_bad_action_reaches_no_share():
    from crowdnav_geo.envs.action import InvalidActionError

    remote = BatchedForecastSubprocVecEnv(2, num_workers=2, config=CONFIG)
    try:
        remote.seed(0)
        remote.reset()
        with pytest.raises(InvalidActionError, match="sub-env 0"):
            remote.step(np.array([[np.nan, 0.0], [0.0, 0.0]], np.float32))
        obs, *_ = remote.step(np.zeros((2, 2), np.float32))  # the pipes stay in step
        assert obs["robot"].shape[0] == 2
    finally:
        remote.close()


def test_training_over_workers_learns_the_same_weights(tmp_path):
    import torch
    from stable_baselines3 import PPO

    from crowdnav_geo.policies.training import train_agent

    weights = []
    for workers in (1, 2):
        card = train_agent(
            tmp_path / f"w{workers}",
            env_id="CrowdGeo-v0",
            config=CONFIG,
            total_timesteps=64,
            n_envs=2,
            workers=workers,
            eval_episodes=0,
            checkpoint_every=0,
            progress=False,
            tensorboard=False,
            algo_kwargs={"n_steps": 16, "batch_size": 16, "n_epochs": 1},
        )
        assert card["workers"] == workers and card["timesteps_done"] == 64
        model = PPO.load(tmp_path / f"w{workers}" / "model.zip", device="cpu")
        weights.append(torch.nn.utils.parameters_to_vector(model.policy.parameters()))
    torch.testing.assert_close(weights[0], weights[1], rtol=0, atol=0)


def test_train_rejects_more_workers_than_envs(tmp_path):
    from crowdnav_geo.cli import main

    assert main(["policy", "train", "--n-envs", "2", "--workers", "3", "--out", str(tmp_path)]) == 2


def test_a_dead_worker_is_named():
    remote = BatchedForecastSubprocVecEnv(2, num_workers=2, config=CONFIG)
    try:
        remote.seed(0)
        remote.reset()
        worker = remote._pool.processes[0]
        worker.kill()
        worker.join(timeout=10)
        with pytest.raises(RuntimeError, match="worker for share 1 died"):
            remote.step(np.zeros((2, 2), np.float32))
    finally:
        remote.close()
