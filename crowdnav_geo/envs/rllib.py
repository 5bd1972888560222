"""Environment creators for RLlib that need no Ray import (RLlib users register them).

RLlib has no default encoder for ``Dict`` observation spaces (it would need a
``FlattenObservations`` connector); these creators hand it one flat ``Box`` per agent instead, the
single-robot env through :class:`~crowdnav_geo.envs.wrappers.FlattenCrowdObservation` and the
multi-robot env with ``flat_observation=True``. With Ray installed::

    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env

    from crowdnav_geo.envs.rllib import rllib_env, rllib_parallel_env

    register_env("crowdgeo", rllib_env)
    register_env("crowdgeo-multi", lambda cfg: ParallelPettingZooEnv(rllib_parallel_env(cfg)))
    # then e.g. PPOConfig().environment("crowdgeo-multi", env_config={"num_robots": 3})

At the time limit every live robot of the multi-robot env is truncated (also one that terminates
on that step), so RLlib's ``__all__`` flags are always set when the episode ends.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym

from crowdnav_geo.envs.wrappers import FlattenCrowdObservation
from crowdnav_geo.errors import ConfigError

#: Keys of ``env_config`` for :func:`rllib_env` (the rest of ``gym.make``'s arguments are fixed).
SINGLE_KEYS = ("id", "config")
#: Keys of ``env_config`` for :func:`rllib_parallel_env`.
PARALLEL_KEYS = ("num_robots", "config", "preset")


def _keys(env_config: Mapping[str, Any] | None, valid: tuple[str, ...]) -> dict[str, Any]:
    chosen = dict(env_config or {})  # RLlib passes an EnvContext, a dict subclass
    unknown = sorted(set(chosen) - set(valid))
    if unknown:
        raise ConfigError(f"env_config: unknown key {unknown[0]!r}; valid keys: {', '.join(valid)}")
    return chosen


def rllib_env(env_config: Mapping[str, Any] | None = None) -> gym.Env[Any, Any]:
    """A single-robot env with a flat ``Box`` observation.

    Args:
        env_config: ``{"id": "CrowdGeo-v0", "config": {...EnvConfig overrides}}``, both optional.

    Raises:
        ConfigError: An unknown key or a bad config.
    """
    chosen = _keys(env_config, SINGLE_KEYS)
    env = gym.make(chosen.get("id", "CrowdGeo-v0"), config=chosen.get("config"))
    return FlattenCrowdObservation(env)


def rllib_parallel_env(env_config: Mapping[str, Any] | None = None) -> Any:
    """A :class:`~crowdnav_geo.envs.multi_robot_env.CrowdGeoParallelEnv` with flat observations.

    Args:
        env_config: ``{"num_robots": 3, "config": {...}, "preset": "circle_crossing"}``, all
            optional.

    Raises:
        ConfigError: An unknown key or a bad config.
    """
    from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv

    chosen = _keys(env_config, PARALLEL_KEYS)
    return CrowdGeoParallelEnv(
        num_robots=chosen.get("num_robots", 3),
        config=chosen.get("config"),
        preset=chosen.get("preset", "circle_crossing"),
        flat_observation=True,
    )
