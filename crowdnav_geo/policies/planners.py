"""The planner registry: hand-written robot policies that act on a ``crowd`` observation.

Every planner is a class registered under a name with :func:`register_planner`; it maps one
observation (the env's flat ``crowd`` or ``crowd_walls`` Dict) to a holonomic action in the unit
disc (velocity / preferred speed) with :meth:`Planner.act`, and forgets any per-episode state with
:meth:`Planner.reset` (call it at every ``env.reset``). Keyword arguments of :func:`make_planner`
override fields of the planner's config dataclass.

Example:
    >>> planner = make_planner("goal")
    >>> sorted(available_planners())[:2]
    ['goal', 'mpc']
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, TypeVar

import numpy as np

from crowdnav_geo.config import apply_overrides
from crowdnav_geo.registry import lookup, registering

#: name -> planner class; filled by the modules in :data:`PLANNER_MODULES` when they are imported.
PLANNERS: dict[str, type[Planner]] = {}
#: Modules that register planners (imported on first use of the registry).
PLANNER_MODULES = (
    "crowdnav_geo.policies.predictive_planner",
    "crowdnav_geo.policies.mpc_planner",
    "crowdnav_geo.policies.reactive_planners",
)

P = TypeVar("P", bound=type)
T = TypeVar("T")


class Planner(ABC):
    """A robot policy without learned weights: ``act(observation) -> action``."""

    name: ClassVar[str] = ""

    @abstractmethod
    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """Holonomic action ``float32 [2]`` in the unit disc for one ``crowd`` observation."""

    def reset(self) -> None:  # noqa: B027  (stateless planners need nothing)
        """Forget per-episode state (warm starts); call it at every ``env.reset``."""

    def __call__(self, observation: Mapping[str, np.ndarray], *_: Any) -> np.ndarray:
        """Alias of :meth:`act`, so a planner can stand in for a policy callable."""
        return self.act(observation)


def register_planner(name: str) -> Callable[[P], P]:
    """Class decorator adding a planner to :data:`PLANNERS` under ``name``."""
    return registering(PLANNERS, name)


def _load_all() -> None:
    for module in PLANNER_MODULES:
        importlib.import_module(module)


def available_planners() -> list[str]:
    """Sorted names of every registered planner."""
    _load_all()
    return sorted(PLANNERS)


def make_planner(name: str, **overrides: Any) -> Planner:
    """The planner registered under ``name``, its config fields overridden by keyword.

    Raises:
        ConfigError: Unknown name (the message suggests a close one) or an unknown config key.
    """
    _load_all()
    cls: type[Planner] = lookup("planner", name, PLANNERS)
    return cls(**overrides)


def build_config(default: T, config: T | None, overrides: Mapping[str, Any]) -> T:
    """``config`` (or ``default``) with keyword ``overrides`` applied; unknown keys raise."""
    base = default if config is None else config
    return apply_overrides(base, dict(overrides), where="planner") if overrides else base


def goal_direction(observation: Mapping[str, np.ndarray], stop_time: float) -> np.ndarray:
    """Action ``float64 [2]`` straight at the goal, slowing to stop on it within ``stop_time`` s."""
    robot = observation["robot"]
    goal = robot[0:2].astype(np.float64)
    distance = float(np.hypot(*goal))
    if distance < 1e-6:
        return np.zeros(2)
    reach = min(1.0, distance / (float(robot[5]) * stop_time))
    return goal / distance * reach


def present_humans(observation: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``[M, 6]`` (dx, dy, vx, vy, radius, present) of the shown humans and their slots."""
    k = observation["human_mask"].shape[-1]
    humans = np.asarray(observation["humans"], dtype=np.float64).reshape(k, -1)
    slots = np.flatnonzero(observation["human_mask"] > 0.5)
    return humans[slots], slots
