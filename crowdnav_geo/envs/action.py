"""Action types, chosen by name through ``config.action.type``.

Each turns a policy's action into the robot's velocity command [m/s] for one control step.
Continuous actions are ``Box(-1, 1)`` and are scaled to the preferred speed here; an action outside
the box is clipped to it (and holonomic ones then to the unit disc), never rejected. A NaN or inf
action, one of the wrong shape, and anything that is not real numbers (complex, strings, bools,
dicts, other objects) raise :class:`InvalidActionError`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from crowdnav_geo.envs.config import EnvConfig
from crowdnav_geo.errors import CrowdGeoError
from crowdnav_geo.registry import lookup, registering


class InvalidActionError(CrowdGeoError, ValueError):
    """An action that is NaN/inf, has the wrong shape, or is not real numbers."""


class ActionType:
    """Base class: a fixed space and a map from actions to velocity commands."""

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.speed = config.robot.preferred_speed

    def space(self) -> spaces.Space[Any]:
        """The action space."""
        raise NotImplementedError

    def velocity(self, action: Any, heading: float) -> tuple[float, float, float]:
        """Map ``action`` to ``(vx, vy, new_heading)`` [m/s, m/s, rad]."""
        raise NotImplementedError


ACTION_TYPES: dict[str, type[ActionType]] = {}


def register_action(name: str) -> Callable[[type[ActionType]], type[ActionType]]:
    """Class decorator adding an action type to :data:`ACTION_TYPES` under ``name``."""
    return registering(ACTION_TYPES, name)


def make_action_type(config: EnvConfig) -> ActionType:
    """The action type named by ``config.action.type``."""
    cls: type[ActionType] = lookup("action.type", config.action.type, ACTION_TYPES)
    return cls(config)


def _real_array(action: Any) -> np.ndarray:
    """``action`` as a numpy array of real numbers (int or float), else InvalidActionError.

    Complex numbers (whose imaginary part a float conversion would drop), strings, bools, dicts
    and arbitrary objects are rejected rather than converted.
    """
    if isinstance(action, str | bytes | Mapping):
        raise InvalidActionError(f"action must be numbers, got {type(action).__name__} {action!r}")
    try:
        array = np.asarray(action)
    except (TypeError, ValueError) as error:  # ragged sequences and the like
        raise InvalidActionError(f"action {action!r} is not an array of numbers: {error}") from None
    if array.dtype.kind not in "iuf":
        raise InvalidActionError(
            f"action must be real numbers (int or float), got dtype {array.dtype}: {action!r}"
        )
    return array


def _two_floats(action: Any) -> tuple[float, float]:
    if type(action) is np.ndarray and action.shape == (2,) and action.dtype.kind in "fiu":
        # the usual case, a float32 array from a policy: no conversion needed before the checks
        v0, v1 = action.tolist()
        a0, a1 = float(v0), float(v1)
        if not (math.isfinite(a0) and math.isfinite(a1)):
            raise InvalidActionError(f"action must be finite, got {[a0, a1]}")
        return a0, a1
    array = _real_array(action).astype(np.float64, copy=False)
    if array.shape != (2,):
        raise InvalidActionError(f"action must have shape (2,), got shape {array.shape}")
    a0, a1 = float(array[0]), float(array[1])
    if not (math.isfinite(a0) and math.isfinite(a1)):
        raise InvalidActionError(f"action must be finite, got {array.tolist()}")
    return a0, a1


def _heading_of(vx: float, vy: float, heading: float) -> float:
    return math.atan2(vy, vx) if vx * vx + vy * vy > 1e-12 else heading


@register_action("holonomic")
class HolonomicAction(ActionType):
    """``Box(-1, 1, (2,))``: the velocity divided by the preferred speed, in world axes.

    The action is clipped to [-1, 1] per component and then to the unit disc, so the speed never
    exceeds the preferred speed. The heading follows the direction of motion.
    """

    def space(self) -> spaces.Box:
        """``Box(-1, 1, (2,), float32)``."""
        return spaces.Box(-1.0, 1.0, (2,), np.float32)

    def velocity(self, action: Any, heading: float) -> tuple[float, float, float]:
        """Clip, scale by the preferred speed, and keep the heading when standing still."""
        a0, a1 = _two_floats(action)
        a0 = min(1.0, max(-1.0, a0))
        a1 = min(1.0, max(-1.0, a1))
        norm = math.hypot(a0, a1)
        if norm > 1.0:
            a0, a1 = a0 / norm, a1 / norm
        vx, vy = a0 * self.speed, a1 * self.speed
        return vx, vy, _heading_of(vx, vy, heading)


@register_action("residual")
class ResidualAction(HolonomicAction):
    """``Box(-1, 1, (2,))``: a correction to a base planner's holonomic action.

    The velocity is that of :class:`HolonomicAction` for ``base + residual_scale * clip(action)``,
    where ``base`` (set by the env from ``config.action.base_planner`` before every step) is the
    planner's action for the current observation. With a zero action the robot does exactly what
    the planner does.
    """

    def __init__(self, config: EnvConfig) -> None:
        super().__init__(config)
        self.scale = config.action.residual_scale
        self.base = np.zeros(2)  # the base planner's action for the current observation

    def velocity(self, action: Any, heading: float) -> tuple[float, float, float]:
        """Add the clipped, scaled correction to the base action, then act as holonomic."""
        a0, a1 = _two_floats(action)
        a0 = self.base[0] + self.scale * min(1.0, max(-1.0, a0))
        a1 = self.base[1] + self.scale * min(1.0, max(-1.0, a1))
        return super().velocity((a0, a1), heading)


@register_action("unicycle")
class UnicycleAction(ActionType):
    """``Box(-1, 1, (2,))``: [speed, turn].

    ``speed`` in [-1, 1] maps to [0, preferred speed]; ``turn`` in [-1, 1] maps to a heading
    change of ``turn * max_turn_rate * dt`` applied before moving. Components are clipped to
    [-1, 1].
    """

    def space(self) -> spaces.Box:
        """``Box(-1, 1, (2,), float32)``."""
        return spaces.Box(-1.0, 1.0, (2,), np.float32)

    def velocity(self, action: Any, heading: float) -> tuple[float, float, float]:
        """Turn, then drive along the new heading."""
        a0, a1 = _two_floats(action)
        speed = (min(1.0, max(-1.0, a0)) + 1.0) * 0.5 * self.speed
        turn = min(1.0, max(-1.0, a1)) * self.config.robot.max_turn_rate * self.config.dt
        heading = math.remainder(heading + turn, math.tau)
        return speed * math.cos(heading), speed * math.sin(heading), heading


@register_action("discrete")
class DiscreteAction(ActionType):
    """``Discrete(1 + num_speeds * num_headings)``: 0 stops; the rest are (speed, heading) pairs.

    Speeds are spaced exponentially up to the preferred speed, ``(e^(i/S) - 1) / (e - 1)`` for
    i = 1..S, and headings evenly over the circle in world axes (CrowdNav's action set for S = 5,
    16 headings). Index ``1 + i * num_headings + j`` is speed i, heading j.
    """

    def __init__(self, config: EnvConfig) -> None:
        super().__init__(config)
        s, h = config.action.num_speeds, config.action.num_headings
        speeds = (np.exp(np.arange(1, s + 1) / s) - 1.0) / (math.e - 1.0) * self.speed
        angles = np.arange(h) * (math.tau / h)
        table = np.zeros((1 + s * h, 2))
        table[1:, 0] = (speeds[:, None] * np.cos(angles)[None, :]).ravel()
        table[1:, 1] = (speeds[:, None] * np.sin(angles)[None, :]).ravel()
        self.velocities = table

    def space(self) -> spaces.Discrete:
        """``Discrete(1 + num_speeds * num_headings)``."""
        return spaces.Discrete(self.velocities.shape[0])

    def velocity(self, action: Any, heading: float) -> tuple[float, float, float]:
        """Look the index up in the action table."""
        try:
            array = _real_array(action)
        except InvalidActionError:
            array = np.zeros(0)  # reported below with the valid range
        if array.shape not in ((), (1,)) or not np.issubdtype(array.dtype, np.integer):
            raise InvalidActionError(
                f"discrete action must be one integer in [0, {self.velocities.shape[0] - 1}], "
                f"got {action!r}"
            )
        index = int(array.reshape(-1)[0])
        if not 0 <= index < self.velocities.shape[0]:
            raise InvalidActionError(
                f"discrete action {index} is out of range [0, {self.velocities.shape[0] - 1}]"
            )
        vx, vy = self.velocities[index]
        return float(vx), float(vy), _heading_of(float(vx), float(vy), heading)
