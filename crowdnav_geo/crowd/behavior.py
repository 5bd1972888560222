"""Pedestrian behaviours: the base class, the registry and the social-force behaviour.

A behaviour decides, once per force update, the velocity each force-driven pedestrian should have
at the end of the update (the world turns it into a constant pymunk force), and for kinematic
pedestrians where they are at any time. All arrays are complex ``x + 1j y``.
"""

from __future__ import annotations

import copy
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np

from crowdnav_geo.crowd.behavior_numba import ARRIVALS, NOT_HANDLED, load_events_kernel
from crowdnav_geo.crowd.config import CrowdConfig
from crowdnav_geo.crowd.social_force import SocialForceModel, arrival_speeds
from crowdnav_geo.errors import ConfigError

if TYPE_CHECKING:
    from crowdnav_geo.crowd.layout import ScenarioLayout
    from crowdnav_geo.crowd.scenarios import Scenario


@dataclass
class AgentState:
    """State of every agent at one instant (robots in rows ``[0, R)``, humans after).

    Attributes:
        time: [s].
        positions: complex ``[R + H]`` m.
        velocities: complex ``[R + H]`` m/s.
        num_robots: R.
    """

    time: float
    positions: np.ndarray
    velocities: np.ndarray
    num_robots: int

    @property
    def humans(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) of the humans, complex ``[H]``."""
        r = self.num_robots
        return self.positions[r:], self.velocities[r:]


class HumanBehavior(ABC):
    """How a crowd's pedestrians move.

    Args:
        config: The crowd configuration.
    """

    name: ClassVar[str] = ""
    #: True if pedestrians may enter, leave or become kinematic during an episode.
    changes_presence: ClassVar[bool] = False
    #: True if ``present(time)`` may change between two ``update`` calls (with the time, as a
    #: recording's tracks do); False lets the simulation check presence once per step.
    presence_follows_time: ClassVar[bool] = True
    #: False if :meth:`kinematic` is all False in every episode (the simulation then skips it).
    may_become_kinematic: ClassVar[bool] = True
    #: Attributes that ``update`` changes; saved and restored around a lookahead.
    mutable_state: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: CrowdConfig) -> None:
        self.config = config
        self.num_humans = 0

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "kinematic" in vars(cls) and "may_become_kinematic" not in vars(cls):
            cls.may_become_kinematic = True  # its own kinematic(): the simulation must ask it

    @abstractmethod
    def reset(self, scenario: Scenario, layout: ScenarioLayout, rng: np.random.Generator) -> None:
        """Start an episode on ``layout`` (whose humans are already in the world)."""

    def save_state(self) -> dict[str, Any]:
        """Copies of the :attr:`mutable_state` attributes (for a lookahead)."""
        return {name: copy.copy(getattr(self, name)) for name in self.mutable_state}

    def restore_state(self, state: dict[str, Any]) -> None:
        """Undo everything ``update`` changed since :meth:`save_state`."""
        for name, value in state.items():
            setattr(self, name, value)

    def kinematic(self) -> np.ndarray:
        """``bool [H]``: pedestrians that are kinematic bodies now (default: none)."""
        return np.zeros(self.num_humans, dtype=bool)

    def present(self, time: float) -> np.ndarray:
        """``bool [H]``: pedestrians in the scene at ``time`` [s] (default: all)."""
        return np.ones(self.num_humans, dtype=bool)

    def update(self, state: AgentState, rng: np.random.Generator) -> None:  # noqa: B027
        """Called at the start of each control step (goal changes, mode switches)."""

    @abstractmethod
    def target_velocities(self, state: AgentState, horizon: float) -> np.ndarray:
        """Velocity ``complex [H]`` m/s each force-driven pedestrian wants after ``horizon`` s."""

    def write_forces(
        self,
        time: float,
        positions: np.ndarray,
        velocities: np.ndarray,
        num_robots: int,
        horizon: float,
        force_scale: float,
        out: np.ndarray,
    ) -> None:
        """Write the force [N] for the next ``horizon`` s on each pedestrian into ``out``.

        ``force_scale * (v_target - v)`` with ``force_scale = mass / horizon`` [kg/s]; rows of
        kinematic pedestrians are ignored by the caller. Subclasses may override it with a fused
        computation (the social-force kernel writes ``out`` directly).

        Args:
            time: [s].
            positions: complex ``[R + H]`` m, robots first.
            velocities: complex ``[R + H]`` m/s.
            num_robots: R.
            horizon: [s].
            force_scale: [kg/s].
            out: complex ``[H]`` N, written in place.
        """
        state = AgentState(time, positions, velocities, num_robots)
        out[:] = (self.target_velocities(state, horizon) - velocities[num_robots:]) * force_scale

    def force_kernel_args(self, horizon: float, force_scale: float) -> tuple[Any, ...] | None:
        """The compiled social-force kernel's arguments for :meth:`write_forces`, if it uses it.

        With them the simulation runs consecutive sub-steps in one compiled call
        (:mod:`~crowdnav_geo.sim.substeps_numba`); None (the default): it calls
        :meth:`write_forces` from Python.
        """
        return None

    def kinematic_positions(self, time: float) -> np.ndarray:
        """Where kinematic pedestrians are at ``time`` [s], complex ``[H]`` m (others: anything)."""
        return np.zeros(self.num_humans, dtype=np.complex128)

    def parked_positions(self) -> np.ndarray:
        """Out-of-the-way positions ``complex [H]`` m for pedestrians not in the scene."""
        return 1.0e4 + 10.0 * np.arange(self.num_humans) + 0j

    def recorded_history(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Where the pedestrians were before the episode started, if the behaviour knows it.

        Args:
            times: ``[T]`` s relative to the episode start (negative), oldest first.

        Returns:
            ``(positions complex [T, H] m, present bool [T, H])`` (a replayed recording), or
            None (the default): the simulation then runs ``config.burn_in`` instead.
        """
        return None


B = TypeVar("B", bound=type[HumanBehavior])

ARRIVAL_SLOWDOWN_M = 1.0  # [m] pedestrians that stop at their goal slow down within this of it
THROUGH_WALK_M = 50.0  # [m] a pedestrian walking through its goal aims this far beyond it
THROUGH_WALK_MAX_DEG = 45.0  # [deg] ... in its heading, unless that is this far off its crossing
AWAY_EPS_S = 1e-9  # [s] slack of "away for a frame period" against the sums of float times

#: name -> HumanBehavior subclass
BEHAVIORS: dict[str, type[HumanBehavior]] = {}


def register_behavior(cls: B) -> B:
    """Class decorator: make ``cls`` available to :func:`make_behavior` under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} needs a non-empty 'name'")
    BEHAVIORS[cls.name] = cls
    return cls


def make_behavior(name: str, config: CrowdConfig) -> HumanBehavior:
    """Instantiate a registered behaviour.

    Raises:
        ConfigError: ``name`` is unknown (the message lists the valid ones).
    """
    _load_builtin()
    if name not in BEHAVIORS:
        raise ConfigError(
            f"unknown pedestrian behaviour {name!r}; valid: {', '.join(sorted(BEHAVIORS))}"
        )
    return BEHAVIORS[name](config)


def simulated_behaviors() -> list[str]:
    """Names valid for ``CrowdConfig.behavior``: the goal-seeking behaviours, sorted."""
    _load_builtin()
    return sorted(n for n, c in BEHAVIORS.items() if issubclass(c, GoalSeekingBehavior))


def check_behavior_name(name: str) -> None:
    """Raise :class:`ConfigError` unless ``name`` can drive a simulated (non-replay) scene."""
    valid = simulated_behaviors()
    if name not in valid:
        raise ConfigError(
            f"CrowdConfig.behavior: unknown pedestrian behaviour {name!r} for simulated scenes; "
            f"valid: {', '.join(valid)}"
        )


def _load_builtin() -> None:
    # importing registers "orca" and "replay"
    import crowdnav_geo.crowd.orca
    import crowdnav_geo.crowd.replay  # noqa: F401


def sample_desired_speeds(config: CrowdConfig, rng: np.random.Generator, count: int) -> np.ndarray:
    """Desired speeds ``[count]`` m/s: Gaussian (HM95), clipped to ``[speed_min, 2 mean]``."""
    sf = config.social_force
    speeds = rng.normal(sf.desired_speed_mean, sf.desired_speed_std, size=count)
    return np.clip(speeds, sf.desired_speed_min, 2 * sf.desired_speed_mean)


class SocialForceCrowd:
    """Shared state of social-force pedestrians: goals, speeds and the force model.

    Used by :class:`SocialForceBehavior` for the whole crowd and by the replay behaviour for the
    pedestrians that react to a robot.
    """

    def __init__(self, config: CrowdConfig, layout: ScenarioLayout, num_robots: int) -> None:
        self.config = config
        self.model = SocialForceModel(
            config.social_force, layout.all_wall_segments(), config.human_radius
        )
        self.num_robots = num_robots
        factor = config.social_force.robot_strength_factor if config.robot_visible else 0.0
        self.robot_strength = np.full(num_robots, factor)
        self._pairs_key = b""

    def update_pairs(
        self, active: np.ndarray, sources_present: np.ndarray, robots_only: np.ndarray | None
    ) -> None:
        """Tell the model which pairs interact (humans are sources after the robots)."""
        key = active.tobytes() + sources_present.tobytes()
        if robots_only is not None:
            key += robots_only.tobytes()
        if key == self._pairs_key:
            return
        valid = active[:, None] & sources_present[None, :]
        h = len(active)
        if robots_only is not None:
            valid[robots_only, self.num_robots :] = False
        valid[np.arange(h), self.num_robots + np.arange(h)] = False
        if not self.config.robot_visible:
            valid[:, : self.num_robots] = False
        radii = np.concatenate(
            [
                np.full(self.num_robots, self.config.robot_radius),
                np.full(h, self.config.human_radius),
            ]
        )
        self.model.set_pairs(valid, radii)
        self._pairs_key = key

    def velocities(
        self,
        state: AgentState,
        targets: np.ndarray,
        desired_speeds: np.ndarray,
        max_speeds: np.ndarray,
        active: np.ndarray,
        sources_present: np.ndarray,
        horizon: float,
        robots_only: np.ndarray | None = None,
        force_scale: float = 0.0,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Capped velocity ``complex [H]`` after ``horizon`` s under the social force.

        Args:
            state: All agents now.
            targets: complex ``[H]`` m, where each pedestrian walks to.
            desired_speeds: ``[H]`` m/s.
            max_speeds: ``[H]`` m/s.
            active: ``bool [H]`` pedestrians that feel forces.
            sources_present: ``bool [R + H]`` agents that exert them.
            horizon: [s].
            robots_only: ``bool [H]`` pedestrians repelled by robots (and walls) only.
            force_scale: If > 0, return the force ``force_scale * (v - v_now)`` [N] instead.
            out: complex ``[H]`` to write the result into.
        """
        positions, velocities = state.humans
        self.update_pairs(active, sources_present, robots_only)
        return self.model.velocities_after(
            horizon,
            positions,
            velocities,
            targets,
            desired_speeds,
            max_speeds,
            state.positions,
            state.velocities,
            self.strength,
            force_scale,
            out,
        )

    def prepare(self, num_humans: int) -> None:
        """Fix the number of humans for the episode (sources are the robots, then the humans)."""
        self.strength = np.concatenate([self.robot_strength, np.ones(num_humans)])


class GoalSeekingBehavior(HumanBehavior):
    """Pedestrians that walk to goals handed out by the scenario (social force, ORCA).

    On arrival (within ``config.goal_tolerance``) of its goal a pedestrian

    - walks on through it and leaves the scene, if ``config.new_goal_on_arrival`` and
      ``config.reenter`` and the scene has open edges (:meth:`Scenario.entries` is not None): it
      keeps its heading until it is ``layout.exit_margin`` beyond the edge, is absent for at least
      one frame period, and comes back in as a new track at an entry point that same margin
      outside, clear of everyone, heading for a goal across the scene. People in the recordings
      come and go like this at the edges of the camera's view; turning round on the spot instead
      adds a reversal to every crossing (docs/results/crowd_realism.md);
    - otherwise gets a new goal from the scenario, if ``config.new_goal_on_arrival`` (it turns);
    - otherwise slows down within ``ARRIVAL_SLOWDOWN_M`` of the goal and stands there.

    Subclasses decide how the walking velocity follows from the steering target and the desired
    speed; absent pedestrians are parked with desired speed 0.
    """

    changes_presence: ClassVar[bool] = True
    presence_follows_time: ClassVar[bool] = False  # exits and entries happen in update only
    may_become_kinematic: ClassVar[bool] = False  # every pedestrian is a dynamic body
    mutable_state: ClassVar[tuple[str, ...]] = (
        "goals",
        "desired_speeds",
        "_present",
        "_passing",
        "_left_at",
        "_entry",
        "_origins",
    )

    def reset(self, scenario: Scenario, layout: ScenarioLayout, rng: np.random.Generator) -> None:
        """Take goals from ``layout`` and the desired speeds from :meth:`sample_speeds`."""
        from crowdnav_geo.crowd.scenarios import Scenario, compiled_exit_region

        self.scenario = scenario
        self.num_humans = len(layout.human_starts)
        self.num_robots = len(layout.robot_starts)
        self.goals = layout.human_goals[:, 0] + 1j * layout.human_goals[:, 1]
        if layout.desired_speeds is not None:
            self.preferred_speeds = np.asarray(layout.desired_speeds, np.float64).copy()
        else:
            self.preferred_speeds = self.sample_speeds(rng, self.num_humans)
        self.desired_speeds = self.preferred_speeds.copy()
        self._plain_targets = type(scenario).steering_targets is Scenario.steering_targets
        cfg = self.config
        self._reenters = (
            cfg.new_goal_on_arrival and cfg.reenter and scenario.entries(rng, 0) is not None
        )
        self._present = np.ones(self.num_humans, dtype=bool)
        self._dynamic = np.zeros(self.num_humans, dtype=bool)  # nobody is kinematic
        self._parked = self.parked_positions()
        self._passing = np.zeros(self.num_humans, dtype=bool)  # walking through their goal
        self._left_at = np.zeros(self.num_humans)  # [s] when the absent ones left
        self._entry = np.zeros(self.num_humans, dtype=np.complex128)  # where they come back
        self._origins = layout.human_starts[:, 0] + 1j * layout.human_starts[:, 1]  # crossing from
        # the compiled departures and returns (see behavior_numba): fixed inputs, a scratch array
        self._events = load_events_kernel()
        self._exit_region = compiled_exit_region(scenario)
        away = cfg.frame_period - AWAY_EPS_S  # the threshold of _leave_and_return
        self._scalars = np.array([0.0, cfg.goal_tolerance, away])
        self._listed = np.zeros(self.num_humans, dtype=np.int64)
        self._count = np.zeros(1, dtype=np.int64)

    def sample_speeds(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """Desired speeds ``[count]`` m/s of a new episode (default: the social-force Gaussian)."""
        return sample_desired_speeds(self.config, rng, count)

    def present(self, time: float) -> np.ndarray:
        """``bool [H]``: those not away between leaving and coming back in."""
        return self._present

    def kinematic(self) -> np.ndarray:
        """``bool [H]``: none (one shared all-False array)."""
        return self._dynamic

    def kinematic_positions(self, time: float) -> np.ndarray:
        """Entry points ``complex [H]`` m of pedestrians coming back in.

        The simulator places entering pedestrians there; none of this behaviour is kinematic.
        """
        return self._entry

    def update(self, state: AgentState, rng: np.random.Generator) -> None:
        """Arrivals (walk through, turn or stop), departures and returns.

        With numba, most steps go through one compiled pass (:meth:`_compiled_update`) with the
        same results; the numpy passes below run where it cannot decide.
        """
        positions, velocities = state.humans
        if self._events is not None and self._compiled_update(state, rng, positions, velocities):
            return
        arrived = np.abs(self.goals - positions) < self.config.goal_tolerance
        # count_nonzero: any(), minus its overhead at a few pedestrians
        if np.count_nonzero(arrived):
            arrived &= self._present & ~self._passing
        if np.count_nonzero(arrived):
            if self._reenters:
                self._walk_through(np.flatnonzero(arrived), positions, velocities)
            elif self.config.new_goal_on_arrival:
                self._new_goals(np.flatnonzero(arrived), positions, rng, self.scenario.new_goals)
            else:
                self.desired_speeds[arrived] = 0.0
        if self._reenters:
            self._leave_and_return(state, rng)

    def _compiled_update(
        self,
        state: AgentState,
        rng: np.random.Generator,
        positions: np.ndarray,
        velocities: np.ndarray,
    ) -> bool:
        """:meth:`update` through the compiled kernel; False where numpy must run it instead.

        Those who arrived are walked through first (in numpy), then the kernel runs again for the
        departures. If that second run cannot decide, the numpy passes still find the same state:
        the walked-through are passing now, and nobody else was near the goal tolerance.
        ``positions`` and ``velocities`` are ``state.humans``.
        """
        self._scalars[0] = state.time
        args: tuple[Any, ...] = (
            self.goals, positions, self._present, self._passing, self._left_at,
            self.desired_speeds, self._parked, self._scalars, self._reenters, self._exit_region,
            self._listed, self._count,
        )  # fmt: skip
        assert self._events is not None
        answer = self._events(*args)
        if answer == ARRIVALS:  # walk them through in numpy, then the departures
            arrived = self._listed[: self._count[0]].copy()
            self._walk_through(arrived, positions, velocities)
            answer = self._events(*args)
        if answer == NOT_HANDLED:
            return False
        if self._count[0]:
            self._reenter(self._listed[: self._count[0]].copy(), state, rng)
        return True

    def _walk_through(
        self, index: np.ndarray, positions: np.ndarray, velocities: np.ndarray
    ) -> None:
        """Pedestrians ``index`` walk on in their heading, towards a point far beyond the goal.

        If the heading is more than ``THROUGH_WALK_MAX_DEG`` off the direction of their crossing
        (origin to goal), they walk on in that direction instead: someone pushed aside just at
        the goal would otherwise leave sideways (along the outer face of a corridor's wall).
        """
        crossing = self.goals[index] - self._origins[index]
        crossing /= np.maximum(np.abs(crossing), 1e-9)
        heading = velocities[index] / np.maximum(np.abs(velocities[index]), 1e-9)
        off = (heading * crossing.conj()).real < math.cos(math.radians(THROUGH_WALK_MAX_DEG))
        heading[off] = crossing[off]
        self.goals[index] = positions[index] + THROUGH_WALK_M * heading
        self._passing[index] = True

    def _leave_and_return(self, state: AgentState, rng: np.random.Generator) -> None:
        positions, _ = state.humans
        present = self._present
        # count_nonzero before any indexing: most steps nobody leaves and nobody is away
        if np.count_nonzero(self._passing):
            passing = np.flatnonzero(self._passing)  # (all present)
            outside = self.scenario.outside(positions[passing])
            if np.count_nonzero(outside):
                leaving = passing[outside]
                present[leaving] = False
                self._passing[leaving] = False
                self._left_at[leaving] = state.time
                self.desired_speeds[leaving] = 0.0
                self.goals[leaving] = self._parked[leaving]
        if np.count_nonzero(present) == present.shape[0]:
            return
        away = ~present & (state.time - self._left_at >= self.config.frame_period - AWAY_EPS_S)
        if not np.count_nonzero(away):
            return
        self._reenter(np.flatnonzero(away), state, rng)

    def _reenter(self, index: np.ndarray, state: AgentState, rng: np.random.Generator) -> None:
        """Bring pedestrians ``index`` (away long enough) back in at entries clear of everyone.

        One entry is drawn for each; one that would overlap someone (a robot, a present
        pedestrian or one just brought in) stays away and tries again at the next step.
        """
        positions, _ = state.humans
        present = self._present
        entries = self.scenario.entries(rng, len(index))
        assert entries is not None
        starts = [complex(x, y) for x, y in entries[0].tolist()]  # exact: x + 1j y
        goals = [complex(x, y) for x, y in entries[1].tolist()]
        cfg = self.config
        # Python complex numbers and floats: at a few pedestrians cheaper than numpy. abs() of a
        # complex is libm's hypot, which np.abs may round differently in the last bit (numpy has
        # its own formula on some CPUs): only an entry exactly at the gap could be decided apart.
        margin = cfg.human_radius + cfg.spawn_clearance
        others = state.positions[: state.num_robots].tolist() + positions[present].tolist()
        room = [cfg.robot_radius + margin] * state.num_robots
        room += [cfg.human_radius + margin] * (len(others) - state.num_robots)
        for start, goal, i in zip(starts, goals, index.tolist(), strict=True):
            if any(abs(other - start) < gap for other, gap in zip(others, room, strict=True)):
                continue  # blocked: try another entry at the next step
            present[i] = True
            self._entry[i] = self._origins[i] = start
            self.goals[i] = goal
            self.desired_speeds[i] = self.preferred_speeds[i]
            others.append(start)
            room.append(2 * cfg.human_radius + cfg.spawn_clearance)

    def _new_goals(
        self,
        index: np.ndarray,
        positions: np.ndarray,
        rng: np.random.Generator,
        draw: Callable[[np.random.Generator, np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        """Replace the goals of pedestrians ``index`` by ``draw(rng, xy [k, 2], goals [k, 2])``."""
        xy = np.column_stack([positions[index].real, positions[index].imag])
        goals = np.column_stack([self.goals[index].real, self.goals[index].imag])
        new = draw(rng, xy, goals)
        self.goals[index] = new[:, 0] + 1j * new[:, 1]

    def _targets(self, positions: np.ndarray) -> np.ndarray:
        if self._plain_targets:
            return self.goals
        return self.scenario.steering_targets(positions, self.goals)

    def _speeds(self, positions: np.ndarray) -> np.ndarray:
        if self.config.new_goal_on_arrival:
            return self.desired_speeds
        # slow down to stand at the goal
        return arrival_speeds(self.desired_speeds, self.goals, positions, 1.0 / ARRIVAL_SLOWDOWN_M)


@register_behavior
class SocialForceBehavior(GoalSeekingBehavior):
    """Every pedestrian walks to its goal under the Helbing & Molnár social force.

    Goals and arrivals as in :class:`GoalSeekingBehavior`.
    """

    name = "social_force"

    def reset(self, scenario: Scenario, layout: ScenarioLayout, rng: np.random.Generator) -> None:
        """Take goals from ``layout`` and draw desired speeds from ``rng``."""
        super().reset(scenario, layout, rng)
        num_robots = len(layout.robot_starts)
        self.crowd = SocialForceCrowd(self.config, layout, num_robots)
        self.crowd.prepare(self.num_humans)
        self.max_speeds = self.preferred_speeds * self.config.social_force.max_speed_factor
        self._all = np.ones(self.num_humans, dtype=bool)
        self._sources = np.ones(num_robots + self.num_humans, dtype=bool)
        self.crowd.update_pairs(self._all, self._sources, None)

    def target_velocities(self, state: AgentState, horizon: float) -> np.ndarray:
        """Social-force velocity of every pedestrian after ``horizon`` s."""
        positions, _ = state.humans
        return self.crowd.velocities(
            state,
            self._targets(positions),
            self._speeds(positions),
            self.max_speeds,
            self._all,
            self._sources,
            horizon,
        )

    def force_kernel_args(self, horizon: float, force_scale: float) -> tuple[Any, ...] | None:
        """What :meth:`write_forces` hands the compiled kernel besides the agents' state.

        None where the forces need Python on every evaluation: the numpy backend, or steering
        targets that depend on where the pedestrians are (corridors, doorways).
        """
        if self.crowd.model.kernel is None or not self._plain_targets:
            return None
        stops = not self.config.new_goal_on_arrival
        return self.crowd.model.kernel_args(
            self.goals,
            self.desired_speeds,
            self.max_speeds,
            self.crowd.strength,
            horizon,
            force_scale,
            self.goals if stops else None,
            1.0 / ARRIVAL_SLOWDOWN_M if stops else 0.0,
        )

    def write_forces(
        self,
        time: float,
        positions: np.ndarray,
        velocities: np.ndarray,
        num_robots: int,
        horizon: float,
        force_scale: float,
        out: np.ndarray,
    ) -> None:
        """The social force itself, written by the kernel into ``out`` (see the base class)."""
        # One call straight into the model: at a few pedestrians the Python layers around the
        # compiled kernel cost more than the kernel; the compiled sub-steps use the same arguments.
        # The slow-down at the goal (:meth:`_speeds`) is computed by the model, in the kernel.
        humans = positions[num_robots:]
        args = self.force_kernel_args(horizon, force_scale)
        if args is not None:
            self.crowd.model.call_kernel(
                args, humans, velocities[num_robots:], positions, velocities, out
            )
            return
        stops = not self.config.new_goal_on_arrival
        self.crowd.model.velocities_after(
            horizon,
            humans,
            velocities[num_robots:],
            self._targets(humans),
            self.desired_speeds,
            self.max_speeds,
            positions,
            velocities,
            self.crowd.strength,
            force_scale,
            out,
            goals=self.goals if stops else None,
            slowdown_distance=ARRIVAL_SLOWDOWN_M if stops else 0.0,
        )
