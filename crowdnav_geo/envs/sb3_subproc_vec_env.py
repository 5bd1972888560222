"""A Stable-Baselines3 ``VecEnv`` of batched-forecast shares spread over processes.

:class:`BatchedForecastSubprocVecEnv` splits ``num_envs`` sub-envs into ``num_workers`` shares.
Each worker process holds a :class:`~crowdnav_geo.envs.sb3_vec_env.BatchedForecastDummyVecEnv` of
its share, with its own forecaster (one forward pass per step for the share), so the worlds and
forecasts of different shares run on different cores while the policy runs in the main process.
Sub-env ``i`` gets seed ``seed + i`` and options ``options[i]`` exactly as in one
``BatchedForecastDummyVecEnv``, so both give the same rollouts.

Example:
    >>> from stable_baselines3 import PPO
    >>> venv = BatchedForecastSubprocVecEnv(8, num_workers=2)  # doctest: +SKIP
    >>> PPO("MultiInputPolicy", venv).learn(10_000)  # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from multiprocessing.connection import Connection
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from crowdnav_geo.envs.config import EnvConfig, env_overrides
from crowdnav_geo.envs.sb3_vec_env import BatchedForecastDummyVecEnv
from crowdnav_geo.envs.share_link import SharePool, check_spin, serve
from crowdnav_geo.envs.vector_env import checked_actions, split_shares


def _serve(
    connection: Connection,
    num_envs: int,
    spin_s: float,
    env_id: str,
    config: dict[str, Any],
    render_mode: str | None,
) -> None:
    """A worker process: serve a share of ``num_envs`` sub-envs (see ``share_link.serve``)."""
    serve(
        connection,
        lambda: BatchedForecastDummyVecEnv(
            num_envs, env_id=env_id, config=config, render_mode=render_mode
        ),
        _answer,
        spin_s,
    )


def _answer(venv: Any, command: str, payload: Any) -> Any:
    """Run one command on the worker's share and return what the parent needs back."""
    if command == "step":
        observations, rewards, dones, infos = venv.step(payload)
        return observations, rewards, dones, infos, list(venv.reset_infos)
    if command == "reset":
        seeds, options = payload
        venv._seeds = seeds
        venv._options = options
        return venv.reset(), list(venv.reset_infos)
    if command == "get_attr":
        name, indices = payload
        return venv.get_attr(name, indices)
    if command == "set_attr":
        name, value, indices = payload
        venv.set_attr(name, value, indices)
        return [None] * len(indices)
    if command == "env_method":
        name, args, kwargs, indices = payload
        return venv.env_method(name, *args, indices=indices, **kwargs)
    if command == "get_images":
        return venv.get_images()
    if command == "env_is_wrapped":
        wrapper_class, indices = payload
        return venv.env_is_wrapped(wrapper_class, indices)
    raise ValueError(f"unknown command {command!r}")


class BatchedForecastSubprocVecEnv(VecEnv):
    """``num_envs`` copies of ``env_id`` in ``num_workers`` processes, forecasts batched per share.

    Args:
        num_envs: Total sub-envs.
        num_workers: Shares, each stepped by its own process; share ``w`` is a contiguous run of
            the sub-envs (the first ones get one more when ``num_envs`` does not divide).
        env_id: A registered CrowdGeo id.
        config: EnvConfig overrides for every sub-env.
        render_mode: ``None`` or ``"rgb_array"`` (frames through ``get_images``).
        start_method: multiprocessing start method (``"spawn"`` is safe with torch).
        local_share, spin_s: Whether this process steps the first share, and the polling window
            of waiting processes, as for
            :class:`~crowdnav_geo.envs.process_vector_env.ProcessBatchedVectorEnv`.
        share_sizes: Sub-envs per share, share 0 first (None: an even split). Where this process
            runs a policy between steps, a smaller share 0 balances the cores.

    Raises:
        ValueError: ``num_workers`` outside ``[1, num_envs]``, a bad ``spin_s`` or
            ``share_sizes``.
        Exception: What building a share raised (a bad config's ``ConfigError``).
    """

    def __init__(
        self,
        num_envs: int,
        num_workers: int = 2,
        env_id: str = "CrowdGeo-v0",
        config: Mapping[str, Any] | EnvConfig | None = None,
        render_mode: str | None = None,
        start_method: str = "spawn",
        local_share: bool = True,
        spin_s: float | None = None,
        share_sizes: Sequence[int] | None = None,
    ) -> None:
        gym.spec(env_id)  # an unknown id fails here, with Gymnasium's message
        self.sizes = split_shares(num_envs, num_workers, share_sizes)
        self._starts = np.cumsum([0, *self.sizes]).tolist()
        check_spin(spin_s, 1)  # a bad value fails before any share is built
        overrides = env_overrides(config)
        self.closed = False
        first = BatchedForecastDummyVecEnv(
            self.sizes[0] if local_share else 1, env_id, overrides, render_mode
        )  # a bad config fails here, before any worker starts
        spaces = (first.observation_space, first.action_space)
        self._pool = SharePool(
            self.sizes,
            first,
            _answer,
            _serve,
            (env_id, overrides, render_mode),
            context=start_method,
            local_share=local_share,
            spin_s=spin_s,
            name=type(self).__name__,
        )
        super().__init__(num_envs, *spaces)

    # ------------------------------------------------------------------ messaging
    def _split(self, indices: VecEnvIndices) -> tuple[dict[int, list[int]], list[int]]:
        """Global indices -> ({worker: local indices}, each asked index's row in the answers).

        The workers answer in worker order; the second list gives, for the ``k``-th asked index,
        its row among the concatenated answers, so results come back in the order asked.
        """
        shares: dict[int, list[int]] = {}
        places: list[tuple[int, int]] = []  # (worker, position in its list) per asked index
        for i in self._get_indices(indices):
            if not 0 <= i < self.num_envs:
                raise IndexError(f"sub-env index {i} outside [0, {self.num_envs})")
            w = int(np.searchsorted(self._starts, i, side="right")) - 1
            local = shares.setdefault(w, [])
            places.append((w, len(local)))
            local.append(i - self._starts[w])
        shares = dict(sorted(shares.items()))
        offsets, total = {}, 0
        for w, local in shares.items():
            offsets[w], total = total, total + len(local)
        return shares, [offsets[w] + position for w, position in places]

    def _call(self, command: str, indices: VecEnvIndices, payload: Any) -> list[Any]:
        """Send ``(command, payload + (local indices,))`` to the workers that hold ``indices``."""
        shares, landing = self._split(indices)
        for w, local in shares.items():
            self._pool.send(w, (command, (*payload, local)))
        answers = [value for answer in self._pool.gather(shares) for value in answer]
        return [answers[row] for row in landing]

    def _share(self, values: list[Any], w: int) -> list[Any]:
        return values[self._starts[w] : self._starts[w + 1]]

    @staticmethod
    def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> VecEnvObs:
        """Reset every sub-env with the seeds and options set through ``seed``/``set_options``."""
        for w in range(len(self.sizes)):
            share = (self._share(self._seeds, w), self._share(self._options, w))
            self._pool.send(w, ("reset", share))
        results = self._pool.gather()
        self.reset_infos = [info for _, infos in results for info in infos]
        self._reset_seeds()
        self._reset_options()
        return self._concat([observations for observations, _ in results])

    def step_async(self, actions: np.ndarray) -> None:
        """Send each share its part of ``actions`` ``[num_envs, ...]``.

        Raises:
            InvalidActionError: A NaN/inf action or a batch of the wrong size (nothing is sent).
        """
        actions = np.asarray(checked_actions(actions, self.num_envs))
        for w in range(len(self.sizes)):
            self._pool.send(w, ("step", actions[self._starts[w] : self._starts[w + 1]]))

    def step_wait(self) -> VecEnvStepReturn:
        """Gather the shares' (observations, rewards, dones, infos) in sub-env order."""
        results = self._pool.gather()
        self.reset_infos = [info for result in results for info in result[4]]
        return (
            self._concat([result[0] for result in results]),
            np.concatenate([result[1] for result in results]),
            np.concatenate([result[2] for result in results]),
            [info for result in results for info in result[3]],
        )

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of each sub-env in ``indices`` (as SB3's ``DummyVecEnv``)."""
        return self._call("get_attr", indices, (attr_name,))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute on each sub-env in ``indices``."""
        self._call("set_attr", indices, (attr_name, value))

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of each sub-env in ``indices``; their return values, in order."""
        return self._call("env_method", indices, (method_name, method_args, method_kwargs))

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Whether each sub-env in ``indices`` is wrapped with ``wrapper_class``."""
        return self._call("env_is_wrapped", indices, (wrapper_class,))

    def get_images(self) -> list[np.ndarray | None]:
        """Each sub-env's ``render()`` frame (``rgb_array`` mode; else None for each)."""
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        for w in range(len(self.sizes)):
            self._pool.send(w, ("get_images", None))
        return [frame for frames in self._pool.gather() for frame in frames]

    def close(self) -> None:
        """Stop the workers (safe to call twice)."""
        if self.closed:
            return
        self.closed = True
        self._pool.close()
