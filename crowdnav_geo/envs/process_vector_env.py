"""Batched-forecast vector envs spread over worker processes.

``ProcessBatchedVectorEnv(num_envs, num_workers)`` runs ``num_workers`` processes, each holding a
:class:`~crowdnav_geo.envs.vector_env.BatchedForecastVectorEnv` of its share of the sub-envs (and
its own forecaster, one forward pass per step for its share). The main process only scatters
actions and gathers results, so worlds and forecasts of different shares run on different cores.
Sub-env ``i`` is seeded ``seed + i`` exactly as in a single ``BatchedForecastVectorEnv``, so both
give the same trajectories.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Mapping, Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crowdnav_geo.envs.config import EnvConfig, env_overrides
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv, expand_seeds, share_sizes


def _worker(connection: Connection, num_envs: int, kwargs: dict[str, Any]) -> None:
    """Serve ``("reset", (seeds, options))``, ``("step", actions)`` and ``("close", None)``."""
    import torch

    torch.set_num_threads(1)
    envs = BatchedForecastVectorEnv(num_envs, **kwargs)
    try:
        while True:
            command, payload = connection.recv()
            if command == "reset":
                seeds, options = payload
                connection.send(("ok", envs.reset(seed=seeds, options=options)))
            elif command == "step":
                connection.send(("ok", envs.step(payload)))
            elif command == "close":
                connection.send(("ok", None))
                break
    except Exception as error:  # report to the parent instead of dying silently
        connection.send(("error", f"{type(error).__name__}: {error}"))
    finally:
        envs.close()
        connection.close()


def _concat_infos(infos: list[dict[str, Any]], sizes: list[int]) -> dict[str, Any]:
    """Concatenate vector-env info dicts (arrays + ``_key`` masks, nested) along the env axis."""
    keys: list[str] = []
    for info in infos:
        keys.extend(k for k in info if k not in keys)
    merged: dict[str, Any] = {}
    for key in keys:
        values = [info.get(key) for info in infos]
        if any(isinstance(v, dict) for v in values):
            merged[key] = _concat_infos([v if isinstance(v, dict) else {} for v in values], sizes)
            continue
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
    """``num_envs`` CrowdGeo sub-envs in ``num_workers`` processes, batched forecasts in each.

    Args:
        num_envs: Total sub-envs.
        num_workers: Processes (each gets ``num_envs / num_workers`` sub-envs, the first ones
            one more when it does not divide).
        env_id, config, preset: As for :class:`BatchedForecastVectorEnv`.
        context: multiprocessing start method (``"spawn"`` is safe with torch).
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
    ) -> None:
        self.sizes = share_sizes(num_envs, num_workers)
        self.num_envs = num_envs
        kwargs: dict[str, Any] = {
            "env_id": env_id,
            "config": env_overrides(config),
            "preset": preset,
        }
        probe = BatchedForecastVectorEnv(1, **kwargs)  # for the spaces, in this process
        self.single_observation_space = probe.single_observation_space
        self.single_action_space = probe.single_action_space
        probe.close()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None
        ctx: Any = mp.get_context(context)
        self._connections: list[Connection] = []
        self._processes: list[Any] = []
        for size in self.sizes:
            parent, child = ctx.Pipe()
            process = ctx.Process(target=_worker, args=(child, size, kwargs), daemon=True)
            process.start()
            child.close()
            self._connections.append(parent)
            self._processes.append(process)

    def _gather(self) -> list[Any]:
        results = []
        for connection in self._connections:
            status, payload = connection.recv()
            if status != "ok":
                raise RuntimeError(f"a ProcessBatchedVectorEnv worker failed: {payload}")
            results.append(payload)
        return results

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset all sub-envs; an int ``seed`` seeds sub-env i with ``seed + i``."""
        seeds = expand_seeds(seed, self.num_envs)
        start = 0
        for connection, size in zip(self._connections, self.sizes, strict=True):
            connection.send(("reset", (seeds[start : start + size], options)))
            start += size
        results = self._gather()
        observations = self._concat_obs([r[0] for r in results])
        return observations, _concat_infos([r[1] for r in results], self.sizes)

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Scatter the actions, step every share in parallel, gather the results."""
        actions = np.asarray(actions)
        start = 0
        for connection, size in zip(self._connections, self.sizes, strict=True):
            connection.send(("step", actions[start : start + size]))
            start += size
        results = self._gather()
        observations = self._concat_obs([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        terminated = np.concatenate([r[2] for r in results])
        truncated = np.concatenate([r[3] for r in results])
        infos = _concat_infos([r[4] for r in results], self.sizes)
        return observations, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the workers."""
        for connection in self._connections:
            try:
                connection.send(("close", None))
                connection.recv()
            except (BrokenPipeError, EOFError):
                pass
        for process in self._processes:
            process.join(timeout=5)

    @staticmethod
    def _concat_obs(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}
