"""Batched-forecast vector envs spread over processes.

``ProcessBatchedVectorEnv(num_envs, num_workers)`` splits the sub-envs into ``num_workers`` shares,
each a :class:`~crowdnav_geo.envs.vector_env.BatchedForecastVectorEnv` with its own forecaster (one
forward pass per step for its share). This process steps the first share itself and one worker
process steps each of the others, so worlds and forecasts of different shares run on different
cores (see :mod:`crowdnav_geo.envs.share_link` for why, for the polling of a waiting process, and
for the autoresets a worker runs right after its reply).
Sub-env ``i`` is seeded ``seed + i`` exactly as in a single ``BatchedForecastVectorEnv``, so both
give the same trajectories.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crowdnav_geo.envs.config import EnvConfig, env_overrides
from crowdnav_geo.envs.share_link import SharePool, check_spin, serve
from crowdnav_geo.envs.vector_env import (
    BatchedForecastVectorEnv,
    checked_actions,
    expand_seeds,
    split_shares,
)


def _answer(envs: BatchedForecastVectorEnv, command: str, payload: Any) -> Any:
    """Run ``("reset", (seeds, options))`` or ``("step", actions)`` on a share."""
    if command == "reset":
        seeds, options = payload
        return envs.reset(seed=seeds, options=options)
    if command == "step":
        return envs.step(payload)
    raise ValueError(f"unknown command {command!r}")


def _worker(connection: Connection, num_envs: int, spin_s: float, kwargs: dict[str, Any]) -> None:
    """A worker process: serve a share of ``num_envs`` sub-envs (see ``share_link.serve``)."""
    serve(
        connection,
        lambda: BatchedForecastVectorEnv(num_envs, **kwargs),
        _answer,
        spin_s,
        idle=BatchedForecastVectorEnv.prefetch_resets,
    )


def _concat_infos(infos: list[dict[str, Any]], sizes: list[int]) -> dict[str, Any]:
    """Concatenate vector-env info dicts (arrays + ``_key`` masks, nested) along the env axis.

    A key that a share lacks gets zeros (``None`` for object arrays), as its ``_key`` mask does.
    """
    keys = dict.fromkeys(key for info in infos for key in info)  # first-seen order
    merged: dict[str, Any] = {}
    for key in keys:
        values = [info.get(key) for info in infos]
        present = [v for v in values if v is not None]
        if any(isinstance(v, dict) for v in values):
            merged[key] = _concat_infos([v if isinstance(v, dict) else {} for v in values], sizes)
        elif len(present) == len(values):  # the common case: every share has the key
            merged[key] = np.concatenate(present)
        else:
            template = next(np.asarray(v) for v in values if v is not None)
            parts = []
            for value, size in zip(values, sizes, strict=True):
                if value is None:
                    fill = None if template.dtype == object else 0
                    value = np.full((size, *template.shape[1:]), fill, dtype=template.dtype)
                parts.append(np.asarray(value))
            merged[key] = np.concatenate(parts)
    return merged


class ProcessBatchedVectorEnv(VectorEnv[Any, Any, Any]):
    """``num_envs`` CrowdGeo sub-envs in ``num_workers`` shares, batched forecasts in each.

    Args:
        num_envs: Total sub-envs.
        num_workers: Shares, each stepped by its own process (each gets ``num_envs /
            num_workers`` sub-envs, the first ones one more when it does not divide).
        env_id, config, preset: As for :class:`BatchedForecastVectorEnv`.
        context: multiprocessing start method (``"spawn"`` is safe with torch).
        local_share: Step the first share in this process (``num_workers - 1`` worker
            processes); False starts a worker process for every share.
        spin_s: How long [s] a waiting process polls before it blocks; None: 0.02 s when every
            process has a core, else 0.
        share_sizes: Sub-envs per share, share 0 first (None: an even split). Where this process
            runs a policy between steps, a smaller share 0 balances the cores.

    Raises:
        ValueError: ``num_workers`` outside ``[1, num_envs]``, a bad ``spin_s`` or
            ``share_sizes``.
        Exception: What building a share raised (a bad config's ``ConfigError``).
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int,
        num_workers: int = 2,
        env_id: str = "CrowdGeo-v0",
        config: Mapping[str, Any] | EnvConfig | None = None,
        preset: str | None = None,
        context: str = "spawn",
        local_share: bool = True,
        spin_s: float | None = None,
        share_sizes: Sequence[int] | None = None,
    ) -> None:
        self.sizes = split_shares(num_envs, num_workers, share_sizes)
        self.num_envs = num_envs
        kwargs: dict[str, Any] = {
            "env_id": env_id,
            "config": env_overrides(config),
            "preset": preset,
        }
        check_spin(spin_s, 1)  # a bad value fails before any share is built
        first = BatchedForecastVectorEnv(self.sizes[0] if local_share else 1, **kwargs)
        self.single_observation_space = first.single_observation_space
        self.single_action_space = first.single_action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None
        self._pool = SharePool(
            self.sizes,
            first,
            _answer,
            _worker,
            (kwargs,),
            context=context,
            local_share=local_share,
            spin_s=spin_s,
            name=type(self).__name__,
        )

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset all sub-envs; an int ``seed`` seeds sub-env i with ``seed + i``."""
        seeds = expand_seeds(seed, self.num_envs)
        start = 0
        for share, size in enumerate(self.sizes):
            self._pool.send(share, ("reset", (seeds[start : start + size], options)))
            start += size
        results = self._pool.gather()
        observations = self._concat_obs([r[0] for r in results])
        return observations, _concat_infos([r[1] for r in results], self.sizes)

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Scatter the actions, step every share in parallel, gather the results.

        Raises:
            InvalidActionError: A NaN/inf action or a batch of the wrong size (nothing moves).
        """
        actions = np.asarray(checked_actions(actions, self.num_envs))
        start = 0
        for share, size in enumerate(self.sizes):
            self._pool.send(share, ("step", actions[start : start + size]))
            start += size
        results = self._pool.gather()
        observations = self._concat_obs([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        terminated = np.concatenate([r[2] for r in results])
        truncated = np.concatenate([r[3] for r in results])
        infos = _concat_infos([r[4] for r in results], self.sizes)
        return observations, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the workers and close the in-process share."""
        self._pool.close()

    @staticmethod
    def _concat_obs(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}
