"""A vector env that forecasts every sub-env's crowd in one batched forward pass.

``gymnasium.vector.SyncVectorEnv`` would call the forecaster once per sub-env and step; here all
sub-envs advance their worlds first, then the histories of those that reached a forecaster frame
are stacked into one ``[B, 8, N_max, 2]`` batch (padded and masked) and forecast together, which is
what makes 16 GNN forecasts cost little more than one.

Autoreset follows Gymnasium 1.x's default ``NEXT_STEP`` mode: the step after a sub-env's episode
ended resets it and returns its first observation with reward 0 and ``terminated = truncated =
False``. :meth:`BatchedForecastVectorEnv.prefetch_resets` may run those resets early, while the
process would otherwise wait (the shares of a multi-process vector env); the step then returns
exactly what it would have computed itself.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crowdnav_geo.envs.action import InvalidActionError
from crowdnav_geo.envs.config import EnvConfig
from crowdnav_geo.envs.crowd_env import CrowdGeoEnv
from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.vector_infos import batch_infos


class BatchedForecastVectorEnv(VectorEnv[Any, Any, Any]):
    """``num_envs`` CrowdGeo sub-envs stepped in lock-step with one forecast batch per step.

    Args:
        num_envs: Number of sub-envs.
        env_id: A registered CrowdGeo id (its preset is used); or pass ``preset``.
        config: EnvConfig overrides shared by all sub-envs.
        preset: Overrides the id's preset.

    Example:
        >>> envs = BatchedForecastVectorEnv(16, config={"num_humans": 20})  # doctest: +SKIP
        >>> obs, infos = envs.reset(seed=0)  # doctest: +SKIP
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int,
        env_id: str = "CrowdGeo-v0",
        config: Mapping[str, Any] | EnvConfig | None = None,
        preset: str | None = None,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if preset is None:
            spec = gym.spec(env_id)
            preset = str(spec.kwargs.get("preset", "circle_crossing"))
        self.envs = [CrowdGeoEnv(config=config, preset=preset) for _ in range(num_envs)]
        self.num_envs = num_envs
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, num_envs)
        self.action_space = batch_space(first.action_space, num_envs)
        self.render_mode = None
        self._autoreset = np.zeros(num_envs, dtype=bool)
        # sub-env -> (first observation, reset info, its RNG state before that reset)
        self._prefetched: dict[int, tuple[dict[str, np.ndarray], dict[str, Any], Any]] = {}
        self._prefetch_error: Exception | None = None
        self._keys = list(first.observation_space.keys())  # type: ignore[attr-defined]

    # ------------------------------------------------------------------ API
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset every sub-env; an int ``seed`` seeds sub-env i with ``seed + i``."""
        seeds = expand_seeds(seed, self.num_envs)
        self._discard_prefetched()
        for env, env_seed in zip(self.envs, seeds, strict=True):
            gym.Env.reset(env, seed=env_seed)
            if options and "config" in options:
                env._reconfigure(options["config"])
            env._begin_episode()
        indices = list(range(self.num_envs))
        self._forecast(indices)
        observations = [env._observe() for env in self.envs]
        infos = batch_infos([env._reset_info() for env in self.envs], self._add_info)
        self._autoreset[:] = False
        return self._stack(observations), infos

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env (resetting those whose episode ended on the previous step).

        Raises:
            InvalidActionError: ``actions`` has not one row per sub-env, or a non-finite value
                (checked before any sub-env moves, so a bad batch changes nothing).
        """
        actions = checked_actions(actions, self.num_envs)
        if self._prefetch_error is not None:
            error, self._prefetch_error = self._prefetch_error, None
            raise error
        stepped, resetting = [], []
        for i, env in enumerate(self.envs):
            if self._autoreset[i]:
                if i not in self._prefetched:
                    env._begin_episode()
                    resetting.append(i)
            else:
                env._advance(actions[i])
                if env._forecast_due:
                    stepped.append(i)
        self._forecast(stepped + resetting)
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        observations = []
        env_infos = []
        for i, env in enumerate(self.envs):
            if i in self._prefetched:
                obs, info, _ = self._prefetched.pop(i)
                observations.append(obs)
            elif self._autoreset[i]:
                observations.append(env._observe())
                info = env._reset_info()
            else:
                obs, reward, term, trunc, info = env._finish_step()
                observations.append(obs)
                rewards[i], terminated[i], truncated[i] = reward, term, trunc
            env_infos.append(info)
        self._autoreset = terminated | truncated
        infos = batch_infos(env_infos, self._add_info)
        return self._stack(observations), rewards, terminated, truncated, infos

    def prefetch_resets(self) -> None:
        """Run now the autoresets that the next :meth:`step` would run first.

        The sub-envs whose episode ended on the last step begin their next episode and are
        forecast together (one batch); :meth:`step` then returns their first observations and
        infos as it would have computed them. It does nothing where a smaller batch could round
        differently (see :meth:`_prefetch_is_exact`). A :meth:`reset` in between discards them
        and puts each sub-env's random generator back. An error is kept and raised by the next
        :meth:`step`.
        """
        pending = [i for i in np.flatnonzero(self._autoreset).tolist() if i not in self._prefetched]
        if not pending or self._prefetch_error is not None or not self._prefetch_is_exact():
            return
        states = {i: self.envs[i].np_random.bit_generator.state for i in pending}  # fresh dicts
        try:
            for i in pending:
                self.envs[i]._begin_episode()
            self._forecast(pending)
            for i in pending:
                env = self.envs[i]
                self._prefetched[i] = (env._observe(), env._reset_info(), states[i])
        except Exception as error:
            self._prefetch_error = error

    def _prefetch_is_exact(self) -> bool:
        """Whether forecasting a few sub-envs gives each exactly what the whole batch would.

        The compiled GNN network computes every scene on its own, but above its slot limit (or
        without numba) the torch network runs, whose batched convolutions may round by batch
        shape; a replayed scene's pedestrian count, and so the batch's width, changes between
        episodes. Envs without a library forecaster and the numpy baselines forecast per scene.
        """
        for env in self.envs:
            uses_compiled = getattr(env._forecaster, "uses_compiled_network", None)
            if uses_compiled is None:
                continue
            if env.config.scenario.startswith("replay"):
                return False
            if not uses_compiled(self.num_envs * env._state_or_fail().num_humans):
                return False
        return True

    def _discard_prefetched(self) -> None:
        """Forget prefetched resets, restoring each sub-env's random generator."""
        for i, (_, _, state) in self._prefetched.items():
            self.envs[i].np_random.bit_generator.state = state
        self._prefetched.clear()
        self._prefetch_error = None

    def close_extras(self, **kwargs: Any) -> None:
        """Close every sub-env."""
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------ helpers
    def _forecast(self, indices: list[int]) -> None:
        """Forecast the sub-envs ``indices``: one batch per library forecaster."""
        forecast_envs([self.envs[i] for i in indices])

    def _stack(self, observations: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        return {key: np.stack([obs[key] for obs in observations]) for key in self._keys}


def checked_actions(actions: Any, num_envs: int) -> Any:
    """``actions`` as an array ``[num_envs, ...]`` when numeric; other kinds pass unchanged.

    Raises:
        InvalidActionError: A numeric batch with another leading size, or a NaN/inf in a row
            (the message names the sub-env).
    """
    array = np.asarray(actions)
    if array.dtype.kind not in "biuf":
        return actions
    if array.ndim == 0 or len(array) != num_envs:
        raise InvalidActionError(
            f"actions must have one row per sub-env ({num_envs}), got shape {array.shape}"
        )
    finite = np.isfinite(array.reshape(num_envs, -1)).all(axis=1)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        raise InvalidActionError(
            f"action of sub-env {bad} must be finite, got {array[bad].tolist()}"
        )
    return array


def forecast_envs(envs: list[CrowdGeoEnv]) -> None:
    """Give each env its forecast for now, in one forward pass per library forecaster."""
    groups: dict[int, list[CrowdGeoEnv]] = {}
    for env in envs:
        if env._forecaster is None:  # none / oracle: per env, no network
            env._apply_forecast(env._compute_forecast())
        else:
            groups.setdefault(id(env._forecaster), []).append(env)
    for members in groups.values():
        requests = [env.forecast_request() for env in members]
        forecasts: list[HumanForecast] = CrowdGeoEnv.predict_forecasts(
            members, [r for r in requests if r is not None]
        )
        for env, forecast in zip(members, forecasts, strict=True):
            env._apply_forecast(forecast)


def expand_seeds(seed: int | Sequence[int | None] | None, num_envs: int) -> list[int | None]:
    """One seed per sub-env: ``seed + i`` for an int, ``None`` for all, or the given list.

    Raises:
        ValueError: A list whose length is not ``num_envs``.
    """
    if seed is None or isinstance(seed, int):
        return [None if seed is None else seed + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"expected {num_envs} seeds, got {len(seeds)}")
    return seeds


def split_shares(num_envs: int, num_workers: int, sizes: Sequence[int] | None = None) -> list[int]:
    """Sub-envs per share: ``sizes`` if given, else ``num_envs`` split as evenly as possible.

    In an even split the first shares get one more. An explicit split lets a process that also
    runs the policy (share 0 of a vector env with ``local_share``) step fewer sub-envs.

    Raises:
        ValueError: ``num_envs < 1``, ``num_workers`` outside ``[1, num_envs]``, or ``sizes`` not
            ``num_workers`` positive counts summing to ``num_envs``.
    """
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    if not 1 <= num_workers <= num_envs:
        raise ValueError(f"num_workers must be in [1, num_envs = {num_envs}], got {num_workers}")
    if sizes is not None:
        counts = [int(size) for size in sizes]
        if len(counts) != num_workers or min(counts) < 1 or sum(counts) != num_envs:
            raise ValueError(
                f"share_sizes must be {num_workers} counts >= 1 summing to num_envs = "
                f"{num_envs}, got {list(sizes)}"
            )
        return counts
    base, extra = divmod(num_envs, num_workers)
    return [base + (1 if w < extra else 0) for w in range(num_workers)]
