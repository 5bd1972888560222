"""A Stable-Baselines3 ``VecEnv`` whose sub-envs' forecasts are made in one batched forward pass.

SB3 trains on its own ``VecEnv`` API (immediate resets, ``terminal_observation`` in the infos),
not on ``gymnasium.vector``; :class:`BatchedForecastDummyVecEnv` is SB3's ``DummyVecEnv`` with
the step split the way :class:`~crowdnav_geo.envs.vector_env.BatchedForecastVectorEnv` splits it,
so PPO with the GNN forecaster in the loop pays for one forward pass per step, not ``n_envs``.

Example:
    >>> from stable_baselines3 import PPO
    >>> venv = BatchedForecastDummyVecEnv(8, config={"num_humans": 10})  # doctest: +SKIP
    >>> PPO("MultiInputPolicy", venv).learn(10_000)  # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from crowdnav_geo.envs.config import EnvConfig, env_overrides
from crowdnav_geo.envs.crowd_env import CrowdGeoEnv
from crowdnav_geo.envs.vector_env import checked_actions, forecast_envs


class BatchedForecastDummyVecEnv(DummyVecEnv):
    """``num_envs`` copies of ``env_id`` (made with ``gym.make``), forecasts batched per step.

    Args:
        num_envs: Number of sub-envs.
        env_id: A registered CrowdGeo id.
        config: EnvConfig overrides for every sub-env.
        render_mode: ``None`` or ``"rgb_array"`` (frames through ``get_images``).
    """

    def __init__(
        self,
        num_envs: int,
        env_id: str = "CrowdGeo-v0",
        config: Mapping[str, Any] | EnvConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        overrides = env_overrides(config)
        super().__init__(
            [
                lambda: gym.make(env_id, config=overrides, render_mode=render_mode)
                for _ in range(num_envs)
            ]
        )
        self.crowd_envs: list[CrowdGeoEnv] = [env.unwrapped for env in self.envs]  # type: ignore[misc]

    def reset(self) -> VecEnvObs:
        """Reset every sub-env (with the seeds/options set through ``seed``/``set_options``)."""
        for i, env in enumerate(self.crowd_envs):
            gym.Env.reset(env, seed=self._seeds[i])
            options = self._options[i] or {}
            if "config" in options:
                env._reconfigure(options["config"])
            env._begin_episode()
        forecast_envs(self.crowd_envs)
        for i, env in enumerate(self.crowd_envs):
            self.reset_infos[i] = env._reset_info()
            self._save_obs(i, env._observe())
        self._reset_seeds()
        self._reset_options()
        return self._obs_from_buf()

    def get_images(self) -> list[np.ndarray | None]:
        """Each sub-env's ``rgb_array`` frame (None for each without that render mode).

        Renders the unwrapped envs: their resets bypass the wrappers (see :meth:`reset`), so
        Gymnasium's order check would refuse the wrapped ``render``.
        """
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return [env.render() for env in self.crowd_envs]

    def step_wait(self) -> VecEnvStepReturn:
        """Advance all worlds, forecast the due ones together, finish, reset the finished ones.

        Raises:
            InvalidActionError: A NaN/inf action or a batch of the wrong size, before any world
                moves.
        """
        self.actions = checked_actions(self.actions, self.num_envs)
        due = []
        for i, env in enumerate(self.crowd_envs):
            env._advance(self.actions[i])
            if env._forecast_due:
                due.append(env)
        forecast_envs(due)
        finished = []
        for i, env in enumerate(self.crowd_envs):
            obs, reward, terminated, truncated, info = env._finish_step()
            self.buf_rews[i] = reward
            self.buf_dones[i] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            self.buf_infos[i] = info
            if self.buf_dones[i]:
                info["terminal_observation"] = obs
                env._begin_episode()
                finished.append(i)
            else:
                self._save_obs(i, obs)
        forecast_envs([self.crowd_envs[i] for i in finished])
        for i in finished:
            env = self.crowd_envs[i]
            self.reset_infos[i] = env._reset_info()
            self._save_obs(i, env._observe())
        return (
            self._obs_from_buf(),
            np.copy(self.buf_rews),
            np.copy(self.buf_dones),
            [dict(info) for info in self.buf_infos],
        )
