"""Gymnasium and PettingZoo environments of crowdnav-geo.

``import crowdnav_geo`` registers the ids; ``gym.make("CrowdGeo-v0")`` builds
:class:`CrowdGeoEnv`. Observation and action types are pluggable by name (see
:mod:`crowdnav_geo.envs.observation` and :mod:`crowdnav_geo.envs.action`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from crowdnav_geo.envs.action import ACTION_TYPES, ActionType, InvalidActionError, register_action
from crowdnav_geo.envs.config import (
    PRESETS,
    EnvConfig,
    env_config_from_file,
    load_env_config,
    make_env_config,
)
from crowdnav_geo.envs.crowd_env import CrowdGeoEnv
from crowdnav_geo.envs.metrics import EpisodeMetrics, aggregate_episodes, metrics_table
from crowdnav_geo.envs.observation import (
    OBSERVATION_TYPES,
    CrowdObservation,
    ObservationType,
    register_observation,
)
from crowdnav_geo.envs.process_vector_env import ProcessBatchedVectorEnv
from crowdnav_geo.envs.vector_env import BatchedForecastVectorEnv
from crowdnav_geo.envs.wrappers import FlattenCrowdObservation

if TYPE_CHECKING:
    from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv


def parallel_env(num_robots: int = 3, **kwargs: Any) -> CrowdGeoParallelEnv:
    """The PettingZoo multi-robot env (``pettingzoo`` convention; imported on first use)."""
    from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv

    return CrowdGeoParallelEnv(num_robots=num_robots, **kwargs)


__all__ = [
    "ACTION_TYPES",
    "OBSERVATION_TYPES",
    "PRESETS",
    "ActionType",
    "BatchedForecastVectorEnv",
    "CrowdGeoEnv",
    "CrowdObservation",
    "EnvConfig",
    "EpisodeMetrics",
    "FlattenCrowdObservation",
    "InvalidActionError",
    "ObservationType",
    "ProcessBatchedVectorEnv",
    "aggregate_episodes",
    "env_config_from_file",
    "load_env_config",
    "make_env_config",
    "metrics_table",
    "parallel_env",
    "register_action",
    "register_observation",
]
