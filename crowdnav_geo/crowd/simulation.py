"""The :class:`CrowdSimulation` facade: one object that the environments step.

One control step (``config.dt``, 0.4 s by default) is split into ``config.physics_substeps`` pymunk
sub-steps (4 by default: a fixed 0.1 s physics step). pymunk detects contacts only at the end of a
step, so two bodies of 0.3 m radius can pass through each other when they close by a diameter
(0.6 m) within one step; at 0.1 s that takes a closing speed of 6 m/s, twice that of a robot at
1 m/s meeting a pedestrian at 2 m/s (at 0.2 s such pairs measurably overlapped). The pedestrians'
behaviour is evaluated ``config.force_updates`` times per control step (4 by default: on every
sub-step; evaluating every 0.2 s measured more contacts and jitter in crowd_realism) and its force
is (re-)applied on every sub-step, because pymunk clears forces after each ``space.step``. Robots
are dynamic bodies whose velocity is set to the command on every sub-step; pymunk resolves every
contact and reports it as a :class:`Collision`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdnav_geo.config import apply_overrides
from crowdnav_geo.crowd.behavior import AgentState, HumanBehavior
from crowdnav_geo.crowd.config import CrowdConfig
from crowdnav_geo.crowd.layout import ScenarioLayout, validate_layout
from crowdnav_geo.crowd.scenarios import Scenario, make_scenario
from crowdnav_geo.errors import ConfigError, SimulationError
from crowdnav_geo.sim.history import HistoryBuffer
from crowdnav_geo.sim.substeps_numba import load_substeps_kernel
from crowdnav_geo.sim.world import AgentKind, Collision, World, safe_substep_distance

#: [m] a move longer than this within one physics sub-step is a teleport, not a walk
_TELEPORT_M = 5.0
_TIME_EPS_S = 1e-9
#: [s] the burn-in goes on at most this much longer while a pedestrian stands on a robot's start
BURN_IN_EXTENSION_S = 10.0
#: layouts drawn before giving up on a robot start that stays occupied after the burn-in
BURN_IN_ATTEMPTS = 5


@dataclass(frozen=True)
class HumanStates:
    """Pedestrians at the current time (``H`` is fixed per episode).

    Attributes:
        positions: ``[H, 2]`` m (absent pedestrians are parked far away, x >= 1e4 m).
        velocities: ``[H, 2]`` m/s.
        radii: ``[H]`` m.
        present: ``bool [H]`` in the scene now.
        goals: ``[H, 2]`` m current goals (replayed pedestrians: their last recorded position).
    """

    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    present: np.ndarray
    goals: np.ndarray


@dataclass(frozen=True)
class AgentArrays:
    """Every agent at the current time, robots first (``R`` robots, then ``H`` humans).

    Attributes:
        positions: ``[R + H, 2]`` m.
        velocities: ``[R + H, 2]`` m/s.
        human_radii: ``[H]`` m.
        human_present: ``bool [H]``.
        robot_goals: ``[R, 2]`` m.
    """

    positions: np.ndarray
    velocities: np.ndarray
    human_radii: np.ndarray
    human_present: np.ndarray
    robot_goals: np.ndarray


@dataclass(frozen=True)
class RobotStates:
    """Robots at the current time.

    Attributes:
        positions: ``[R, 2]`` m.
        velocities: ``[R, 2]`` m/s.
        radii: ``[R]`` m.
        goals: ``[R, 2]`` m.
    """

    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    goals: np.ndarray


def _xy(values: np.ndarray) -> np.ndarray:
    return np.column_stack([values.real, values.imag])


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


class CrowdSimulation:
    """Pedestrians, robots and walls in one pymunk world, stepped at the control rate.

    Args:
        config: A :class:`CrowdConfig`, or a dict of overrides of the default one.

    Example:
        >>> sim = CrowdSimulation({"num_humans": 5})
        >>> sim.reset(np.random.default_rng(0))
        >>> collisions = sim.step(np.zeros((1, 2)))
        >>> sim.humans.positions.shape
        (5, 2)
    """

    def __init__(self, config: CrowdConfig | Mapping[str, Any] | None = None) -> None:
        if isinstance(config, CrowdConfig):
            self.config = config
        else:
            self.config = apply_overrides(CrowdConfig(), config, where="crowd config")
        cfg = self.config
        if cfg.physics_substeps % cfg.force_updates:
            raise ConfigError(
                f"crowd config: physics_substeps ({cfg.physics_substeps}) must be a multiple of "
                f"force_updates ({cfg.force_updates})"
            )
        self.scenario: Scenario = make_scenario(cfg.scenario, cfg)
        # the fastest robot command [m/s] whose sub-step moves stay within contact detection
        self._speed_limit = safe_substep_distance(cfg.robot_radius, cfg.human_radius) / (
            cfg.physics_dt
        )
        # per control step: sub-step length [s], sub-steps per force evaluation, the horizon of
        # one evaluation [s] and its force scale [kg/s] (from the config, fixed for this object)
        per_force = cfg.physics_substeps // cfg.force_updates
        horizon = cfg.physics_dt * per_force
        self._timing = (cfg.physics_dt, per_force, horizon, cfg.human_mass / horizon)
        self._world: World | None = None
        self._segments: tuple[ScenarioLayout | None, np.ndarray] = (None, np.zeros((0, 2, 2)))
        self._time_origin = 0.0  # world time [s] at which the episode began (after a burn-in)
        self.history = HistoryBuffer(cfg.history_frames, 0)

    # ------------------------------------------------------------------ episode
    def reset(
        self,
        rng: np.random.Generator,
        num_robots: int | None = None,
        layout: ScenarioLayout | None = None,
        *,
        _attempt: int = 0,
    ) -> None:
        """Build a new episode: walls, humans, robots and goals; then its past.

        Pedestrians start with a past, so that forecasters see real histories at the first step:
        a replayed recording fills the history with its frames before the start; a simulated
        crowd walks for ``config.burn_in`` seconds first (see :meth:`_burn_in`; the robots are
        absent meanwhile, and the time restarts at 0 after it). Should a pedestrian still stand
        on a robot's start after the burn-in and its extension, the layout is drawn again from
        ``rng`` (up to ``BURN_IN_ATTEMPTS`` layouts), so the same ``rng`` gives the same episode.

        Args:
            rng: Source of every random draw of the episode (spawns, goals, speeds).
            num_robots: Robots in the episode (default ``config.num_robots``).
            layout: Use this layout instead of drawing one from the scenario.

        Raises:
            SimulationError: Spawns that cannot be placed, overlap, or goals inside walls; a
                robot's start occupied after the burn-in (of a given ``layout``, or of every
                drawn one).
        """
        cfg = self.config
        attempt, redraw = _attempt, layout is None
        num_robots = cfg.num_robots if num_robots is None else num_robots
        if num_robots < 0:
            raise ConfigError(f"num_robots must be >= 0, got {num_robots}")
        self._rng = rng
        if layout is None:
            layout = self.scenario.generate(rng, cfg.num_humans, num_robots)
        validate_layout(
            layout, cfg.human_radius, cfg.robot_radius, where=f"scenario {cfg.scenario!r}"
        )
        self.layout = layout
        self.num_robots = len(layout.robot_starts)
        behavior = self.scenario.make_behavior()
        world = World(cfg.physics_dt)
        world.add_walls(layout.walls, layout.obstacles)
        world.add_agents(
            AgentKind.ROBOT,
            layout.robot_starts,
            np.full(self.num_robots, cfg.robot_radius),
            np.full(self.num_robots, cfg.robot_mass),
        )
        num_humans = len(layout.human_starts)
        world.add_agents(
            AgentKind.HUMAN,
            layout.human_starts,
            np.full(num_humans, cfg.human_radius),
            np.full(num_humans, cfg.human_mass),
        )
        self._world = world
        self._behavior: HumanBehavior = behavior
        behavior.reset(self.scenario, layout, rng)
        self._robot_goals = np.asarray(layout.robot_goals, np.float64).reshape(-1, 2).copy()
        self._human_radii = _read_only(np.full(num_humans, cfg.human_radius))
        self._robot_radii = _read_only(np.full(self.num_robots, cfg.robot_radius))
        self._robot_goals = _read_only(self._robot_goals)
        self._kinematic = np.zeros(num_humans, dtype=bool)
        self._present = np.zeros(num_humans, dtype=bool)
        self._apply_presence(behavior.present(0.0), previous=None)  # a new episode
        self._sync_kinematic()
        self._positions, self._velocities = world.read_state_complex()
        self._command = np.zeros(self.num_robots, dtype=np.complex128)
        self._forces = np.zeros(world.num_rows, dtype=np.complex128)
        self._time_origin = 0.0
        self.history = HistoryBuffer(cfg.history_frames, num_humans)
        recorded = self._record_past(behavior)
        self.history.append(_xy(self._positions[self.num_robots :]), self._present)
        self._next_frame = cfg.frame_period
        self._cache: dict[str, Any] = {}
        if not recorded and cfg.burn_in > 0.0 and not self._burn_in():
            if not redraw or attempt + 1 >= BURN_IN_ATTEMPTS:
                raise SimulationError(
                    f"scenario {cfg.scenario!r}: a robot's start was still occupied by a "
                    f"pedestrian after the burn-in ({cfg.burn_in} s + {BURN_IN_EXTENSION_S} s)"
                    + (f" on {BURN_IN_ATTEMPTS} drawn layouts" if redraw else "")
                )
            self.reset(rng, num_robots, None, _attempt=attempt + 1)

    def _record_past(self, behavior: HumanBehavior) -> bool:
        """Fill the history with the behaviour's recorded past (replay); False if it has none."""
        cfg = self.config
        past = behavior.recorded_history(
            -cfg.frame_period * np.arange(cfg.history_frames - 1, 0, -1)
        )
        if past is None:
            return False
        positions, present = past
        for frame, seen in zip(positions, present, strict=True):
            self.history.append(_xy(frame), seen)
        return True

    def _burn_in(self) -> bool:
        """Walk the crowd before the episode, robots parked far away; then restart the time at 0.

        Whole control steps run until at least ``config.burn_in`` has passed, the time lies on the
        frame grid and every robot's start is clear of every present pedestrian by
        ``robot_radius + human_radius + spawn_clearance``, for at most ``BURN_IN_EXTENSION_S``
        more. Parked robots are more than 1e4 m from everyone: no pedestrian sees them, none
        touches them, and they do not move. Collisions of the burn-in are dropped.

        Returns:
            False if a robot's start was still occupied at the end (nothing is reset then).
        """
        world = self._require_world()
        cfg = self.config
        r = self.num_robots
        rows = np.arange(r)
        starts = np.asarray(self.layout.robot_starts, np.float64).reshape(-1, 2)
        world.teleport(rows, _xy(-1.0e4 - 10.0 * np.arange(r) - 1.0e4j))
        self._positions, self._velocities = world.read_state_complex()
        still = np.zeros((r, 2))
        minimum = math.ceil(cfg.burn_in / cfg.dt - 1e-6)
        limit = minimum + math.ceil(BURN_IN_EXTENSION_S / cfg.dt - 1e-6)
        for steps in range(limit + 1):
            if steps >= minimum:
                frames = world.time / cfg.frame_period
                aligned = abs(frames - round(frames)) < 1e-6
                if (aligned or steps == limit) and self._starts_clear(starts):
                    break
            if steps == limit:
                return False
            self.step(still)
        world.teleport(rows, starts)
        world.pop_collisions()
        self._positions, self._velocities = world.read_state_complex()
        self._time_origin = world.time
        self._cache.clear()
        return True

    def _starts_clear(self, starts: np.ndarray) -> bool:
        """Whether every robot start ``[R, 2]`` m is clear of the present pedestrians."""
        cfg = self.config
        humans = self._positions[self.num_robots :][self._present]
        if len(starts) == 0 or len(humans) == 0:
            return True
        gaps = np.abs((starts[:, 0] + 1j * starts[:, 1])[:, None] - humans[None, :])
        return bool(gaps.min() >= cfg.robot_radius + cfg.human_radius + cfg.spawn_clearance)

    def _require_world(self) -> World:
        if self._world is None:
            raise SimulationError("call reset(rng) before stepping the simulation")
        return self._world

    def _apply_presence(
        self, present: np.ndarray, previous: np.ndarray | None
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Park pedestrians that left and bring in those that entered (``previous`` None: all).

        Returns:
            ``(rows int [n], positions complex [n] m)`` per teleport: the agents' rows and where
            they now stand (at rest).
        """
        world = self._require_world()
        r = self.num_robots
        self._present = present.copy()
        if previous is None:
            changed_out = np.flatnonzero(~present)
            changed_in = np.zeros(0, dtype=np.int64)
        else:
            # (bool [H] -> indices; the method, minus np.flatnonzero's Python layers)
            changed_out = (previous > present).nonzero()[0]  # was present, is not
            changed_in = (present > previous).nonzero()[0]
        moves = []
        if len(changed_out):
            parked = self._behavior.parked_positions()[changed_out]  # a fresh complex array
            moves.append((changed_out + r, parked))
        if len(changed_in):
            entry = self._behavior.kinematic_positions(world.time)[changed_in]
            moves.append((changed_in + r, entry))
        for rows, points in moves:
            world.teleport(rows, points.view(np.float64).reshape(-1, 2))
        return moves

    def _update_presence(self) -> None:
        """Apply entries and exits at the current time (behaviours with ``changes_presence``)."""
        world = self._require_world()
        present = self._behavior.present(world.time)
        if present.tobytes() != self._present.tobytes():  # array_equal, minus its overhead
            moves = self._apply_presence(present, previous=self._present)
            if self._behavior.may_become_kinematic:
                self._sync_kinematic()  # may change body types: read everything back
                self._positions, self._velocities = world.read_state_complex()
            else:  # the state pymunk now holds, without reading it back
                self._positions, self._velocities = world.teleported_state(
                    (self._positions, self._velocities), moves
                )

    def _sync_kinematic(self) -> None:
        kinematic = self._behavior.kinematic()
        if kinematic.tobytes() == self._kinematic.tobytes():  # array_equal, minus its overhead
            return
        world = self._require_world()
        for i in np.flatnonzero(kinematic != self._kinematic):
            world.set_kinematic(self.num_robots + int(i), bool(kinematic[i]))
        self._kinematic = kinematic.copy()

    # ------------------------------------------------------------------ stepping
    def _check_command(self, robot_velocities: Any) -> np.ndarray:
        """Robot command ``[R, 2]`` m/s -> complex ``[R]``; raise on a bad shape or NaN/inf.

        Also rejects commands that are not real numbers (complex, strings) and speeds above
        :func:`~crowdnav_geo.sim.world.safe_substep_distance` per physics sub-step, at which
        pymunk could miss a contact (the robot would pass through walls and people).
        """
        raw = robot_velocities
        if not isinstance(raw, np.ndarray):
            raw = np.asarray(raw)
        if raw.dtype.kind not in "iuf":
            raise SimulationError(
                f"robot_velocities must be real numbers (m/s), got dtype {raw.dtype}"
            )
        command = np.ascontiguousarray(raw, dtype=np.float64)
        if command.shape != (self.num_robots, 2):
            raise SimulationError(
                f"robot_velocities must have shape [{self.num_robots}, 2] (m/s), "
                f"got {command.shape}"
            )
        values = command.ravel().tolist()  # Python floats: cheaper than numpy at R = 1
        if not math.isfinite(sum(values)):  # any NaN/inf makes the sum non-finite
            finite = np.isfinite(command).all(axis=1)
            bad = int(np.flatnonzero(~finite)[0]) if not finite.all() else 0
            raise SimulationError(
                f"robot_velocities[{bad}] = {command[bad].tolist()} is not finite (NaN or inf)"
            )
        velocities = command.view(np.complex128).reshape(-1)
        cfg = self.config
        limit = self._speed_limit
        pairs = iter(values)  # (x, y) per robot: abs(complex) as for the complex array's items
        if self.num_robots and max(map(abs, map(complex, pairs, pairs))) > limit * (1 + 1e-9):
            bad = int(np.argmax(np.abs(velocities)))
            raise SimulationError(
                f"robot_velocities[{bad}] = {abs(velocities[bad]):.3g} m/s exceeds "
                f"{limit:.3g} m/s, the most at which {cfg.physics_dt:.4g} s physics sub-steps "
                "see every contact; raise physics_substeps or lower the speed"
            )
        return velocities

    def step(self, robot_velocities: Any) -> list[Collision]:
        """Advance one control step with the robots driven at ``robot_velocities``.

        Args:
            robot_velocities: ``[R, 2]`` m/s, held for the whole step.

        Returns:
            Collisions that began during the step, in the order pymunk found them.

        Raises:
            SimulationError: A command of the wrong shape or with NaN/inf, or a state that became
                non-finite.
        """
        world = self._require_world()
        cfg = self.config
        command = self._check_command(robot_velocities)
        self._command = command
        behavior = self._behavior
        r = self.num_robots
        behavior.update(AgentState(world.time, self._positions, self._velocities, r), self._rng)
        maybe_kinematic = behavior.changes_presence and behavior.may_become_kinematic
        if maybe_kinematic:
            self._sync_kinematic()
        kinematic = self._kinematic
        any_kinematic = maybe_kinematic and bool(np.count_nonzero(kinematic))
        h, substeps, horizon, force_scale = self._timing
        forces = self._forces
        check_presence = behavior.changes_presence
        if check_presence and not behavior.presence_follows_time:
            # presence changes in ``update`` only: nothing to apply after the first sub-step if
            # this step's update changed nothing (most steps)
            present = behavior.present(world.time)
            check_presence = present.tobytes() != self._present.tobytes()
        done = 0
        force_args = None if any_kinematic else behavior.force_kernel_args(horizon, force_scale)
        kernel = None if force_args is None else load_substeps_kernel()
        if kernel is not None and force_args is not None:
            done, check_presence = self._compiled_substeps(
                kernel, command, force_args, substeps, check_presence
            )
        for k in range(done, cfg.force_updates * substeps):
            if k % substeps == 0:
                human_forces = forces[r:]
                behavior.write_forces(
                    world.time, self._positions, self._velocities, r, horizon, force_scale,
                    human_forces,
                )  # fmt: skip
                if any_kinematic:
                    human_forces[kinematic] = 0.0
            velocities = self._velocities
            velocities[:r] = command
            if any_kinematic:
                ahead = behavior.kinematic_positions(world.time + h)
                humans = velocities[r:]
                # Only those present now and after the sub-step walk to their recorded
                # position; one entering or leaving stands still and is teleported after the
                # sub-step (walking in from its parking place would be a 1e5 m/s body that
                # throws whatever it touches across the scene).
                walking = kinematic & self._present & behavior.present(world.time + h)
                humans[kinematic] = 0.0
                humans[walking] = (ahead[walking] - self._positions[r:][walking]) / h
            previous = self._positions
            self._positions, self._velocities = world.advance(velocities, forces)
            if check_presence:
                self._update_presence()
                # entries and exits made by update are applied after the first sub-step
                check_presence = behavior.presence_follows_time
            if self._next_frame <= world.time + _TIME_EPS_S:
                self._record_frames(previous, world.time - h, world.time)
        # NaN/inf in a velocity reaches the positions within a sub-step, so positions suffice.
        # (A sum of Python complex numbers: a third of np.sum's time at a few agents. Like
        # np.sum it is non-finite where an entry is NaN or inf or the entries are absurd.)
        if not math.isfinite(abs(sum(self._positions.tolist()))):
            self._raise_non_finite()
        self._cache.clear()
        collisions = world.pop_collisions()
        if collisions and self._time_origin:  # world time -> episode time
            origin = self._time_origin
            collisions = [dataclasses.replace(c, time=c.time - origin) for c in collisions]
        return collisions

    def _compiled_substeps(
        self,
        kernel: Any,
        command: np.ndarray,
        force_args: tuple[Any, ...],
        per_force: int,
        check_presence: bool,
    ) -> tuple[int, bool]:
        """The step's sub-steps in compiled runs, stopping for presence and frames in Python.

        The same sequence as the Python loop in :meth:`step`: presence is checked after the first
        sub-step, and frames are recorded at the end of the sub-step in which they fall due.

        Returns:
            ``(sub-steps done, check_presence)``; fewer than all if the world could not run them
            compiled, and the caller goes on in Python.
        """
        world = self._require_world()
        behavior = self._behavior
        total = self.config.force_updates * per_force
        h = self.config.physics_dt
        done = 0
        while done < total:
            count = 1 if check_presence else total - done
            result = world.run_substeps(
                kernel,
                (self._positions, self._velocities),
                command,
                self._forces,
                force_args,
                (done, count, per_force),
                self._next_frame,
            )
            if result is None:
                break
            ran, self._positions, self._velocities, previous = result
            done += ran
            if check_presence:
                self._update_presence()
                check_presence = behavior.presence_follows_time
            if self._next_frame <= world.time + _TIME_EPS_S:
                self._record_frames(previous, world.time - h, world.time)
        return done, check_presence

    def _raise_non_finite(self) -> None:
        bad_rows = ~(np.isfinite(self._positions) & np.isfinite(self._velocities))
        if not bad_rows.any():  # the sums overflowed: absurd but finite values
            bad_rows = np.abs(self._positions) > 1e150
        bad = int(np.flatnonzero(bad_rows)[0]) if bad_rows.any() else 0
        r = self.num_robots
        who = f"robot {bad}" if bad < r else f"human {bad - r}"
        raise SimulationError(
            f"the state of {who} became NaN or inf (or absurdly large) at t = {self.time:.2f} s"
        )

    def _record_frames(self, previous: np.ndarray, t0: float, t1: float) -> None:
        """Append history frames whose times fall in ``(t0, t1]`` (linear interpolation)."""
        while self._next_frame <= t1 + _TIME_EPS_S:
            alpha = (self._next_frame - t0) / (t1 - t0)
            humans = self._positions[self.num_robots :]
            if alpha < 1.0 - 1e-6:
                before = previous[self.num_robots :]
                # a pedestrian teleported during the sub-step (entering from or leaving to its
                # parking place) is recorded where it is now, not somewhere in between
                moved = humans - before
                humans = np.where(np.abs(moved) > _TELEPORT_M, humans, before + alpha * moved)
            self.history.append_complex(humans, self._present)
            self._next_frame += self.config.frame_period

    # ------------------------------------------------------------------ views
    @property
    def time(self) -> float:
        """Episode time [s]: 0 at the end of :meth:`reset` (after any burn-in)."""
        return self._require_world().time - self._time_origin

    @property
    def humans(self) -> HumanStates:
        """Pedestrian positions, velocities, radii, presence and goals (cached per step)."""
        if "humans" not in self._cache:
            r = self.num_robots
            self._cache["humans"] = HumanStates(
                positions=self._positions[r:].copy().view(np.float64).reshape(-1, 2),
                velocities=self._velocities[r:].copy().view(np.float64).reshape(-1, 2),
                radii=self._human_radii,
                present=self._present.copy(),
                goals=self._behavior_goals(),
            )
        return self._cache["humans"]

    def agent_arrays(self) -> AgentArrays:
        """Positions and velocities of robots and humans together, for per-step readers.

        Fresh copies each step (cached per step), robots first: the lean form of
        :attr:`robots` and :attr:`humans` that an environment reads every step.
        """
        if "agents" not in self._cache:
            self._cache["agents"] = AgentArrays(
                positions=self._positions.view(np.float64).reshape(-1, 2).copy(),
                velocities=self._velocities.view(np.float64).reshape(-1, 2).copy(),
                human_radii=self._human_radii,
                human_present=self._present.copy(),
                robot_goals=self._robot_goals,
            )
        return self._cache["agents"]

    def _behavior_goals(self) -> np.ndarray:
        goals = getattr(self._behavior, "goals", None)
        if goals is None:
            return np.zeros((self._behavior.num_humans, 2))
        return (
            np.ascontiguousarray(goals, dtype=np.complex128).copy().view(np.float64).reshape(-1, 2)
        )

    @property
    def robots(self) -> RobotStates:
        """Robot positions, velocities, radii and goals (cached per step)."""
        if "robots" not in self._cache:
            r = self.num_robots
            self._cache["robots"] = RobotStates(
                positions=self._positions[:r].copy().view(np.float64).reshape(-1, 2),
                velocities=self._velocities[:r].copy().view(np.float64).reshape(-1, 2),
                radii=self._robot_radii,
                goals=self._robot_goals,
            )
        return self._cache["robots"]

    def set_robot_goals(self, goals: np.ndarray) -> None:
        """Replace the robots' goals ``[R, 2]`` m (the environment may choose its own)."""
        goals = np.asarray(goals, dtype=np.float64)
        if goals.shape != (self.num_robots, 2) or not np.isfinite(goals).all():
            raise SimulationError(f"robot goals must be finite with shape [{self.num_robots}, 2]")
        check = ScenarioLayout(
            walls=self.layout.walls, obstacles=self.layout.obstacles, robot_goals=goals
        )
        validate_layout(
            check, self.config.human_radius, self.config.robot_radius, where="robot goals"
        )
        self._robot_goals = _read_only(goals.copy())
        self._cache.clear()

    @property
    def walls(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Wall segments ``((x0, y0), (x1, y1))`` m (obstacle polygons are in :attr:`obstacles`)."""
        return [
            ((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))) for a, b in self.layout.walls
        ]

    @property
    def obstacles(self) -> list[np.ndarray]:
        """Obstacle polygons, each ``[K, 2]`` m."""
        return list(self.layout.obstacles)

    @property
    def wall_segments(self) -> np.ndarray:
        """Every wall and obstacle edge as one ``[S, 2, 2]`` array (for observations)."""
        layout, segments = self._segments
        if layout is not self.layout:  # the layout changes only at reset
            segments = self.layout.all_wall_segments()
            self._segments = (self.layout, segments)
        return segments

    # ------------------------------------------------------------------ lookahead
    def lookahead(self, steps: int) -> np.ndarray:
        """Future pedestrian positions at the next ``steps`` history frames, from a copy.

        The behaviour is re-run on a numpy copy of the state, without pymunk: robots keep their
        last commanded velocity, pedestrians get the same goal changes (from a copy of the random
        generator; the behaviour's own state is saved and restored, so the real simulation is
        untouched) but contacts are not resolved. Replayed pedestrians follow their recording.

        Args:
            steps: Number of future frames (``config.frame_period`` apart, 12 for the forecaster).

        Returns:
            ``[steps, H, 2]`` m; rows of absent pedestrians hold their parked position.
        """
        world = self._require_world()
        behavior = self._behavior
        saved = behavior.save_state()
        rng = copy.deepcopy(self._rng)
        try:
            return self._run_lookahead(behavior, rng, steps, world.time)
        finally:
            behavior.restore_state(saved)

    def _run_lookahead(
        self, behavior: HumanBehavior, rng: np.random.Generator, steps: int, start: float
    ) -> np.ndarray:
        cfg = self.config
        r = self.num_robots
        positions, velocities = self._positions.copy(), self._velocities.copy()
        command = self._command
        h = cfg.physics_dt
        substeps = cfg.physics_substeps // cfg.force_updates
        horizon = h * substeps
        out = np.zeros((steps, len(positions) - r, 2))
        acceleration = np.zeros(len(positions) - r, dtype=np.complex128)
        next_frame, frame, count = self._next_frame, 0, 0
        seen = self._present.copy()
        while frame < steps:
            time = start + count * h
            behavior.update(AgentState(time, positions, velocities, r), rng)
            kinematic = behavior.kinematic()
            any_kinematic = bool(kinematic.any())
            for _ in range(cfg.force_updates):
                time = start + count * h
                # the force per unit mass, i.e. the acceleration held over the horizon
                behavior.write_forces(
                    time, positions, velocities, r, horizon, 1.0 / horizon, acceleration
                )
                if any_kinematic:
                    acceleration[kinematic] = 0.0
                for _ in range(substeps):
                    count += 1
                    time = start + count * h
                    records = next_frame <= time + _TIME_EPS_S
                    previous = positions[r:].copy() if records else positions[r:]
                    # pymunk's order: move with the current velocity, then apply the force
                    positions[:r] += command * h
                    positions[r:] += velocities[r:] * h
                    velocities[:r] = command
                    velocities[r:] += acceleration * h
                    if any_kinematic:
                        ahead = behavior.kinematic_positions(time)
                        humans_p, humans_v = positions[r:], velocities[r:]
                        humans_v[kinematic] = (ahead[kinematic] - humans_p[kinematic]) / h
                        humans_p[kinematic] = ahead[kinematic]
                    if behavior.changes_presence:  # exits and entries, as _update_presence
                        present = behavior.present(time)
                        if not np.array_equal(present, seen):
                            left, entered = seen & ~present, ~seen & present
                            humans_p, humans_v = positions[r:], velocities[r:]
                            humans_p[left] = behavior.parked_positions()[left]
                            humans_p[entered] = behavior.kinematic_positions(time)[entered]
                            humans_v[left | entered] = 0.0
                            seen = present.copy()
                    while records and frame < steps and next_frame <= time + _TIME_EPS_S:
                        alpha = (next_frame - (time - h)) / h
                        now = previous + alpha * (positions[r:] - previous)
                        out[frame] = _xy(now)
                        frame += 1
                        next_frame += cfg.frame_period
        return out
