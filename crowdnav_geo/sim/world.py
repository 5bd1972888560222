"""The pymunk world: circular robots and pedestrians, static walls, fixed-dt sub-steps, collisions.

Every agent is a circular body. Robots and social-force pedestrians are dynamic bodies; replayed
pedestrians are kinematic bodies (infinite mass: they follow their recording and push, but are never
pushed). Walls and obstacles are static segments and polygons.

Agents are addressed by *row*: rows are numbered in the order agents were added, and every array
the world reads or writes is ``[rows, ...]`` in that order. Internally the rows are exchanged with
pymunk in one batch per sub-step (``pymunk.batch``), which is what keeps a step of a small crowd in
the tens of microseconds.

Contacts are reported through ``space.on_collision(..., begin=...)``: a :class:`Collision` is
recorded when two shapes *start* touching, so a robot pressed against a pedestrian for several
steps is one collision, reported on the sub-step it began.

Speeds are bounded: after every sub-step a dynamic body faster than ``max_speed`` (15 m/s by
default, far above any walking or commanded speed) is slowed to it, so a contact impulse can never
throw a body across the scene. A world can be pickled and deep-copied (``copy.deepcopy``): the
batch buffers are rebuilt on load, and every shape carries its owner, so the copy reports the same
collisions. pymunk does not keep its contact cache in a copy; a copy made while bodies touch starts
their contact afresh (a touching pair reports a new collision at the copy's first sub-step).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Literal

import numpy as np
import pymunk
import pymunk.batch as pymunk_batch

from crowdnav_geo.errors import ConfigError, SimulationError
from crowdnav_geo.sim.substeps_numba import FRAME_DUE, TOO_FAST

CollisionKind = Literal["robot-human", "robot-wall", "robot-robot", "human-human", "human-wall"]

WALL_THICKNESS_M = 0.05  # [m] radius of wall segments; thin enough to look like a line
COLLISION_SLOP_M = (
    0.01  # [m] overlap pymunk tolerates before pushing apart (its default 0.1 is large)
)
OVERLAP_CORRECTION = (
    0.9  # fraction of an overlap pymunk removes per sub-step (default ~0.7 at 0.2 s)
)
#: [s] tolerance of "a history frame falls due at the end of this sub-step" (float times)
_FRAME_EPS_S = 1e-9
MAX_BODY_SPEED_MS = 15.0  # [m/s] dynamic bodies are slowed to this after every sub-step
#: Attribute every shape of a world carries: ``(AgentKind, index among its kind)``.
OWNER_ATTRIBUTE = "crowdgeo_owner"


def safe_substep_distance(radius: float, other_radius: float) -> float:
    """Largest distance [m] a body may move in one sub-step without pymunk missing a contact.

    pymunk checks contacts only at the end of a sub-step. A body of ``radius`` that moves less than
    ``radius + WALL_THICKNESS_M`` cannot cross a wall's centre line between two checks, and one
    that moves less than half the contact distance ``radius + other_radius`` to a body coming the
    other way at most as fast cannot pass through it.

    Args:
        radius: [m] the moving body.
        other_radius: [m] the bodies it may meet.
    """
    return min(radius + WALL_THICKNESS_M, 0.5 * (radius + other_radius))


_READ_FIELDS = pymunk_batch.BodyFields.POSITION | pymunk_batch.BodyFields.VELOCITY
_WRITE_FIELDS = pymunk_batch.BodyFields.VELOCITY | pymunk_batch.BodyFields.FORCE


_DYNAMIC = pymunk.Body.DYNAMIC


class AgentKind(IntEnum):
    """Collision types of the shapes in the world."""

    ROBOT = 1
    HUMAN = 2
    WALL = 3


_PAIR_KINDS: dict[tuple[AgentKind, AgentKind], CollisionKind] = {
    (AgentKind.ROBOT, AgentKind.HUMAN): "robot-human",
    (AgentKind.ROBOT, AgentKind.WALL): "robot-wall",
    (AgentKind.ROBOT, AgentKind.ROBOT): "robot-robot",
    (AgentKind.HUMAN, AgentKind.HUMAN): "human-human",
    (AgentKind.HUMAN, AgentKind.WALL): "human-wall",
}


@dataclass(frozen=True)
class Collision:
    """Two shapes that started touching.

    Attributes:
        kind: Which pair, e.g. ``"robot-human"``; the first word names ``a``, the second ``b``.
        a: Index of the first body among its kind (robot index, or the lower human index).
        b: Index of the second body among its kind (human, robot or wall index).
        time: Simulation time at the end of the sub-step in which contact began [s].
    """

    kind: CollisionKind
    a: int
    b: int
    time: float


class _CollisionRecorder:
    """The ``begin`` callback of every pair of kinds: records :class:`Collision` s.

    A separate object (not a bound method of :class:`World`) so that the space does not point back
    at its world: a world is freed by reference counting, without waiting for the cycle collector.
    """

    def __init__(self) -> None:
        self.collisions: list[Collision] = []
        # [s] end of the sub-step being stepped; an array, so that compiled sub-steps can set it
        self.clock = np.zeros(1)

    @property
    def time_end(self) -> float:
        """[s] End of the sub-step being stepped."""
        return float(self.clock[0])

    @time_end.setter
    def time_end(self, value: float) -> None:
        self.clock[0] = value

    def __call__(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        shape_a, shape_b = arbiter.shapes
        body_a, body_b = shape_a.body, shape_b.body
        if (
            body_a is not None
            and body_b is not None
            and body_a.body_type != _DYNAMIC
            and body_b.body_type != _DYNAMIC
        ):
            # Two replayed (kinematic) pedestrians may overlap in the recording: not a collision.
            arbiter.process_collision = False
            return
        _, index_a = getattr(shape_a, OWNER_ATTRIBUTE)
        _, index_b = getattr(shape_b, OWNER_ATTRIBUTE)
        if data in ("robot-robot", "human-human") and index_a > index_b:
            index_a, index_b = index_b, index_a
        self.collisions.append(Collision(data, index_a, index_b, float(self.clock[0])))


class _BufferPool:
    """``pymunk.batch.Buffer`` s shared by every world of the process.

    pymunk allocates a buffer's C arrays and never frees them, so a world made per episode would
    leak them; buffers go back to the pool when their world is freed. Read buffers (grown by pymunk)
    and write buffers (pointed at numpy memory) are kept apart: pymunk must never grow the latter.
    """

    def __init__(self) -> None:
        self.free: dict[str, list[pymunk_batch.Buffer]] = {"read": [], "write": []}

    def take(self, kind: str) -> pymunk_batch.Buffer:
        """A cleared buffer of ``kind`` ("read" or "write")."""
        free = self.free[kind]
        buffer = free.pop() if free else pymunk_batch.Buffer()
        buffer.clear()
        return buffer

    def give(self, kind: str, buffer: pymunk_batch.Buffer) -> None:
        """Return a buffer once nothing uses it."""
        self.free[kind].append(buffer)


_BUFFERS = _BufferPool()


def _dismantle_space(space: pymunk.Space) -> None:
    """Break the cycles pymunk keeps a space in, once nothing will step it again.

    Each collision handler holds the space (which holds the handlers); without that link the
    space, and its C memory, is freed by reference counting as soon as its world is. Called by a
    finalizer of the world: nothing may step the space afterwards. Silently does nothing on a
    pymunk without these attributes.
    """
    try:
        for handler in space._handlers.values():
            handler._space = None  # type: ignore[assignment]
        space._handlers.clear()
    except AttributeError:  # pragma: no cover - another pymunk version
        pass


class World:
    """A pymunk space stepped at a fixed physics sub-step.

    Args:
        physics_dt: Sub-step length [s]; the caller steps ``physics_dt`` at a time.
        solver_iterations: pymunk solver iterations per sub-step.
        max_speed: [m/s] a dynamic body faster than this after a sub-step is slowed to it.

    Raises:
        ConfigError: ``physics_dt`` or ``max_speed`` is not a positive finite number.
    """

    def __init__(
        self,
        physics_dt: float,
        *,
        solver_iterations: int = 10,
        max_speed: float = MAX_BODY_SPEED_MS,
    ) -> None:
        if not (math.isfinite(physics_dt) and physics_dt > 0):
            raise ConfigError(f"physics_dt must be a positive number of seconds, got {physics_dt}")
        if not (math.isfinite(max_speed) and max_speed > 0):
            raise ConfigError(f"max_speed must be a positive number of m/s, got {max_speed}")
        self.physics_dt = float(physics_dt)
        self.max_speed = float(max_speed)
        self._max_speed_sq = self.max_speed**2
        self.space = pymunk.Space()
        self.space.iterations = solver_iterations
        self.space.collision_slop = COLLISION_SLOP_M
        self.space.collision_bias = (1.0 - OVERLAP_CORRECTION) ** (1.0 / self.physics_dt)
        self.time = 0.0
        self._recorder = _CollisionRecorder()
        self._bodies: list[pymunk.Body] = []
        self.num_rows = 0  # agents (robots and humans) in the world
        self._kinds: list[AgentKind] = []
        self._kind_index: list[int] = []
        self._kind_counts = {AgentKind.ROBOT: 0, AgentKind.HUMAN: 0, AgentKind.WALL: 0}
        self._masses = np.zeros(0)
        self._write_array = np.zeros((0, 2), dtype=np.complex128)
        self._native_rows: np.ndarray | None = None
        self._substeps = 0
        self._attach_buffers()
        for (kind_a, kind_b), name in _PAIR_KINDS.items():
            self.space.on_collision(kind_a, kind_b, begin=self._recorder, data=name)

    def _attach_buffers(self) -> None:
        """Take batch buffers from the pool; they go back when this world is freed.

        Also breaks pymunk's own reference cycles (collision handlers and the space) when the
        world is freed, so that the space and its C memory go at once rather than at the next run
        of the cycle collector (a world per episode otherwise piles up).
        """
        self._read_buffer = _BUFFERS.take("read")
        self._write_buffer = _BUFFERS.take("write")
        weakref.finalize(self, _BUFFERS.give, "read", self._read_buffer)
        weakref.finalize(self, _BUFFERS.give, "write", self._write_buffer)
        weakref.finalize(self, _dismantle_space, self.space)
        self._order_dirty = True

    @property
    def collisions(self) -> list[Collision]:
        """Collisions recorded since the last :meth:`pop_collisions`."""
        return self._recorder.collisions

    # ------------------------------------------------------------------ copying
    def __getstate__(self) -> dict[str, Any]:
        """Everything but the batch buffers and their raw C handles (rebuilt on load)."""
        state = self.__dict__.copy()
        for name in ("_read_buffer", "_write_buffer", "_io", "_native_rows"):
            state.pop(name, None)
        state["_write_array"] = np.zeros((0, 2), dtype=np.complex128)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore a pickled or copied world with fresh batch buffers."""
        self.__dict__.update(state)
        self._native_rows = None
        self._attach_buffers()

    # ------------------------------------------------------------------ building
    def add_walls(self, segments: np.ndarray, polygons: list[np.ndarray] | None = None) -> None:
        """Add static wall segments ``[S, 2, 2]`` m and convex polygons (each ``[K, 2]`` m)."""
        static = self.space.static_body
        self._order_dirty = True  # the static body joins pymunk's iteration once it has shapes
        shapes: list[pymunk.Shape] = []
        for start, end in np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2):
            shapes.append(pymunk.Segment(static, tuple(start), tuple(end), WALL_THICKNESS_M))
        for polygon in polygons or []:
            vertices = [tuple(v) for v in np.asarray(polygon, dtype=np.float64)]
            shapes.append(pymunk.Poly(static, vertices))
        for shape in shapes:
            shape.collision_type = AgentKind.WALL
            shape.friction = 0.0
            shape.elasticity = 0.0
            setattr(shape, OWNER_ATTRIBUTE, (AgentKind.WALL, self._kind_counts[AgentKind.WALL]))
            self._kind_counts[AgentKind.WALL] += 1
        self.space.add(*shapes)

    def add_agents(
        self,
        kind: AgentKind,
        positions: np.ndarray,
        radii: np.ndarray,
        masses: np.ndarray,
        kinematic: np.ndarray | None = None,
    ) -> np.ndarray:
        """Add circular agents and return their rows.

        Args:
            kind: ``AgentKind.ROBOT`` or ``AgentKind.HUMAN``.
            positions: ``[n, 2]`` m.
            radii: ``[n]`` m.
            masses: ``[n]`` kg (ignored for kinematic bodies).
            kinematic: ``bool [n]``; True makes a kinematic body. Default: all dynamic.

        Returns:
            ``int64 [n]`` rows of the new agents.
        """
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        count = len(positions)
        kinematic = np.zeros(count, bool) if kinematic is None else np.asarray(kinematic, bool)
        first_row = len(self._bodies)
        for i in range(count):
            if kinematic[i]:
                body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            else:
                body = pymunk.Body(float(masses[i]), math.inf)
            body.position = (float(positions[i, 0]), float(positions[i, 1]))
            shape = pymunk.Circle(body, float(radii[i]))
            shape.collision_type = kind
            shape.friction = 0.0
            shape.elasticity = 0.0
            setattr(shape, OWNER_ATTRIBUTE, (kind, self._kind_counts[kind]))
            self._bodies.append(body)
            self._kinds.append(kind)
            self._kind_index.append(self._kind_counts[kind])
            self._kind_counts[kind] += 1
            self.space.add(body, shape)
        self._masses = np.concatenate([self._masses, np.asarray(masses, np.float64).reshape(-1)])
        self.num_rows = len(self._bodies)
        self._order_dirty = True
        return np.arange(first_row, first_row + count)

    # ------------------------------------------------------------------ state
    def set_kinematic(self, row: int, kinematic: bool) -> None:
        """Switch one agent between a kinematic body and a dynamic one of its original mass."""
        body = self._bodies[row]
        if kinematic == (body.body_type == pymunk.Body.KINEMATIC):
            return
        if kinematic:
            body.body_type = pymunk.Body.KINEMATIC
        else:
            body.body_type = pymunk.Body.DYNAMIC
            body.mass = float(self._masses[row])
            body.moment = math.inf
        self._order_dirty = True

    def is_kinematic(self) -> np.ndarray:
        """``bool [rows]``: which agents are kinematic bodies now."""
        return np.array([b.body_type == pymunk.Body.KINEMATIC for b in self._bodies], dtype=bool)

    def teleport(self, rows: np.ndarray, positions: np.ndarray) -> None:
        """Place agents at ``positions [n, 2]`` m with zero velocity (entering, leaving)."""
        points = np.asarray(positions, dtype=np.float64).reshape(-1, 2).tolist()
        rows_list = np.asarray(rows).reshape(-1).tolist()
        calls = _TELEPORT_CALLS
        if calls is None:  # pymunk's public API (another pymunk build)
            for row, point in zip(rows_list, points, strict=True):
                body = self._bodies[row]
                body.position = point
                body.velocity = (0.0, 0.0)
                self.space.reindex_shapes_for_body(body)
            return
        # the C calls behind those three setters, without their Python layers
        set_position, set_velocity, reindex = calls
        space = self.space._space
        for row, point in zip(rows_list, points, strict=True):
            body = self._bodies[row]._body
            set_position(body, point)
            set_velocity(body, (0.0, 0.0))
            reindex(space, body)

    def teleported_state(
        self,
        state: tuple[np.ndarray, np.ndarray],
        moves: Iterable[tuple[np.ndarray, np.ndarray]],
    ) -> tuple[np.ndarray, np.ndarray]:
        """What :meth:`read_state_complex` returns right after ``teleport(rows, points)`` calls.

        Built from the state before the teleports instead of read back from pymunk: those rows
        at their points and at rest, every speed limited as a read limits it. The bits are a
        read's, provided ``state`` is what the last read or sub-step left and no body changed
        type since.

        Args:
            state: complex ``[rows]`` positions [m] and velocities [m/s] (not modified).
            moves: ``(rows int [n], points complex [n] m)`` of each teleport.

        Returns:
            ``(positions, velocities)``, complex ``[rows]``, fresh arrays.
        """
        positions, velocities = state[0].copy(), state[1].copy()
        for rows, points in moves:
            positions[rows] = points
            velocities[rows] = 0.0
        self._limit_speeds(velocities)
        return positions, velocities

    def _refresh_order(self) -> None:
        """Map pymunk's body iteration order to rows and size the batch buffers to match.

        The batch writer walks *every* body pymunk iterates, the walls' static body included, so
        the write buffer holds a record for each of them (zeros for the static body).
        """
        self._read_buffer.clear()
        pymunk_batch.get_space_bodies(
            self.space, pymunk_batch.BodyFields.BODY_ID, self._read_buffer
        )
        native_ids = np.frombuffer(self._read_buffer.int_buf(), dtype=np.uintp)
        row_of_id = {body.id: row for row, body in enumerate(self._bodies)}
        native_rows = np.array([row_of_id.get(int(i), -1) for i in native_ids], dtype=np.int64)
        agent_rows = native_rows[native_rows >= 0]
        if len(agent_rows) != self.num_rows or set(agent_rows.tolist()) != set(
            range(self.num_rows)
        ):
            raise SimulationError("pymunk's bodies do not match the world's agents")
        prefix = bool(np.array_equal(native_rows[: self.num_rows], np.arange(self.num_rows)))
        # Fast path: agents first, in row order (what pymunk does unless bodies change type).
        self._native_rows = None if prefix else native_rows
        self._write_array = np.zeros((len(native_ids), 2), dtype=np.complex128)
        self._write_buffer.set_float_buf(self._write_array.view(np.float64).reshape(-1))
        self._io = _BatchIO(self.space, self._read_buffer, self._write_buffer)
        self._order_dirty = False

    def read_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities of every agent, by row.

        Returns:
            ``(positions [rows, 2] m, velocities [rows, 2] m/s)``, fresh arrays.
        """
        positions, velocities = self.read_state_complex()
        return _as_xy(positions), _as_xy(velocities)

    def read_state_complex(self) -> tuple[np.ndarray, np.ndarray]:
        """Like :meth:`read_state`, as complex ``x + 1j y`` arrays ``[rows]`` (fresh copies)."""
        if self._order_dirty:
            self._refresh_order()
        native = self._io.read(self._read_buffer)
        if self._native_rows is None:
            state = native[: self.num_rows]
        else:
            state = np.empty((self.num_rows, 2), dtype=np.complex128)
            agents = self._native_rows >= 0
            state[self._native_rows[agents]] = native[agents]
        velocities = state[:, 1].copy()
        self._limit_speeds(velocities)
        return state[:, 0].copy(), velocities

    def substep(self, velocities: np.ndarray, forces: np.ndarray) -> None:
        """Set every agent's velocity and force, then advance the space by ``physics_dt``.

        pymunk clears forces after each step, so callers pass them again on every sub-step. pymunk
        moves bodies with the velocity they have at the start of the step and then integrates the
        force into the velocity (the force acts from the next sub-step on).

        Args:
            velocities: complex ``[rows]`` m/s (for force-driven bodies: their current velocity).
            forces: complex ``[rows]`` N (zero for velocity-driven and kinematic bodies).
        """
        if self._order_dirty:
            self._refresh_order()
        out = self._write_array
        if self._native_rows is None:
            out[: self.num_rows, 0] = velocities
            out[: self.num_rows, 1] = forces
        else:
            agents = self._native_rows >= 0
            out[agents, 0] = velocities[self._native_rows[agents]]
            out[agents, 1] = forces[self._native_rows[agents]]
        self._io.write(self._write_buffer)
        self._recorder.time_end = (self._substeps + 1) * self.physics_dt
        self._io.step(self.physics_dt)
        self._substeps += 1
        self.time = self._substeps * self.physics_dt

    def _limit_speeds(self, velocities: np.ndarray) -> None:
        """Slow dynamic bodies faster than :attr:`max_speed`, in pymunk and in ``velocities``.

        Args:
            velocities: complex ``[rows]`` m/s just read back, corrected in place.
        """
        if float(np.vdot(velocities, velocities).real) <= self._max_speed_sq:
            return  # no body can be too fast (one comparison in the common case)
        speeds_sq = velocities.real**2 + velocities.imag**2
        for row in np.flatnonzero(speeds_sq > self._max_speed_sq).tolist():
            body = self._bodies[row]
            if body.body_type != _DYNAMIC:
                continue  # kinematic bodies move as told
            scale = self.max_speed / math.sqrt(speeds_sq[row])
            velocities[row] *= scale
            body.velocity = (velocities[row].real, velocities[row].imag)

    def advance(self, velocities: np.ndarray, forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`substep` followed by :meth:`read_state_complex` (one call per sub-step).

        The common case (agents first in pymunk's order, fast I/O available) runs with the
        fewest Python operations, since at a handful of bodies they cost more than the physics.
        """
        if self._order_dirty:
            self._refresh_order()
        io = self._io
        if self._native_rows is not None or not io.fast:
            self.substep(velocities, forces)
            return self.read_state_complex()
        out = self._write_array
        n = self.num_rows
        out[:n, 0] = velocities
        out[:n, 1] = forces
        io.write(self._write_buffer)
        self._recorder.time_end = (self._substeps + 1) * self.physics_dt
        io.step(self.physics_dt)
        self._substeps += 1
        self.time = self._substeps * self.physics_dt
        native = io.read(self._read_buffer)
        velocities = native[:n, 1].copy()
        self._limit_speeds(velocities)
        return native[:n, 0].copy(), velocities

    def run_substeps(
        self,
        kernel: Callable[..., Any],
        state: tuple[np.ndarray, np.ndarray],
        command: np.ndarray,
        forces: np.ndarray,
        force_args: tuple[Any, ...],
        steps: tuple[int, int, int],
        next_frame: float,
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
        """Up to ``count`` sub-steps in one compiled call (social-force crowds), or None.

        The same sub-steps as :meth:`advance` with the force kernel run before every
        ``per_force``-th, the robots driven at ``command``: see
        :mod:`~crowdnav_geo.sim.substeps_numba`. It stops after the sub-step at whose end a
        history frame at ``next_frame`` [s] falls due. None: this world cannot (bodies not in row
        order, a body changed since the last step); the caller loops in Python.

        Args:
            kernel: :func:`~crowdnav_geo.sim.substeps_numba.load_substeps_kernel`'s function.
            state: complex ``[rows]`` positions [m] and velocities [m/s] now (not modified).
            command: complex ``[R]`` m/s of the robots (rows ``[0, R)``).
            forces: complex ``[rows]`` N; the force kernel writes the humans' rows.
            force_args: The force kernel's arguments after ``sources``' (``force_kernel_args``).
            steps: ``(first, count, per_force)``: index of the first sub-step within the
                control step, how many to run, and sub-steps per force evaluation.
            next_frame: [s] world time of the next history frame.

        Returns:
            ``(ran, positions, velocities, previous)``: sub-steps run, the state after them and
            the positions before the last one (fresh arrays).
        """
        if self._order_dirty:
            self._refresh_order()
        io = self._io
        if self._native_rows is not None or not io.fast:
            return None
        if io._view is None:  # no read since the bodies were last listed: read once (no effect)
            io.read(self._read_buffer)
        space = self.space
        if space._bodies_to_check:
            return None
        first, count, per_force = steps
        positions, velocities = state[0].copy(), state[1].copy()
        previous = np.empty_like(positions)
        ran = 0
        while ran < count:
            space._locked = True
            try:
                done, flags = kernel(
                    io.pointers,
                    io.write_head,
                    io._write_count,
                    self._write_array,
                    io.read_head,
                    io._view,
                    positions,
                    velocities,
                    previous,
                    command,
                    forces,
                    force_args,
                    first + ran,
                    count - ran,
                    per_force,
                    self._substeps,
                    self.physics_dt,
                    self._recorder.clock,
                    next_frame,
                    _FRAME_EPS_S,
                    self._max_speed_sq,
                )
            finally:
                space._locked = False
            ran += done
            self._substeps += done
            self.time = self._substeps * self.physics_dt
            if flags < 0:  # pymunk moved its read array: read through the public path
                previous[:] = positions
                native = io.read(self._read_buffer)
                positions[:] = native[: self.num_rows, 0]
                velocities[:] = native[: self.num_rows, 1]
                self._limit_speeds(velocities)
                flags = FRAME_DUE if next_frame <= self.time + _FRAME_EPS_S else 0
            if flags & TOO_FAST:
                self._limit_speeds(velocities)
            if flags & FRAME_DUE:
                break
        return ran, positions, velocities, previous

    @property
    def masses(self) -> np.ndarray:
        """``[rows]`` kg."""
        return self._masses

    def pop_collisions(self) -> list[Collision]:
        """Return the collisions recorded since the last call and forget them."""
        recorder = self._recorder
        collisions, recorder.collisions = recorder.collisions, []
        return collisions


def _teleport_calls() -> tuple[Callable[..., Any], ...] | None:
    """The C setters of a pymunk body's position and velocity, and its shapes' reindexing."""
    try:
        from pymunk._chipmunk import lib

        return lib.cpBodySetPosition, lib.cpBodySetVelocity, lib.cpSpaceReindexShapesForBody
    except (ImportError, AttributeError):  # pragma: no cover - another pymunk build
        return None


_TELEPORT_CALLS = _teleport_calls()


def _as_xy(values: np.ndarray) -> np.ndarray:
    """Complex ``[n]`` -> float ``[n, 2]`` (x, y)."""
    return np.column_stack([values.real, values.imag])


class _BatchIO:
    """``pymunk.batch`` reads and writes and ``Space.step`` without their per-call Python overhead.

    At a few bodies the public wrappers cost more than the physics (a cffi struct allocated per
    call, flag arithmetic, bookkeeping of deferred adds). This calls the same pymunk 7 C functions
    with pre-built arguments, and falls back to the public API if pymunk's internals differ or a
    deferred operation is pending. ``tests/sim`` checks that both paths give identical states.
    """

    def __init__(self, space: pymunk.Space, read: pymunk_batch.Buffer, write: pymunk_batch.Buffer):
        self.space = space
        self.fast = False
        self._view: np.ndarray | None = None
        self._view_ptr: Any = None
        self._view_num = -1
        try:
            from pymunk._chipmunk import ffi, lib

            self._each_body = lib.cpSpaceEachBody
            self._space_step = lib.cpSpaceStep
            self._space_ptr = space._space
            self._get = ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched")
            self._set = ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched")
            self._read_data = ffi.new("pmBatchedData *")
            self._read_data.fields = _READ_FIELDS.value
            self._read_data.floatArray = read._float_arr
            self._read_data.intArray = read._int_arr
            self._write_data = ffi.new("pmBatchedData *")
            self._write_data.fields = _WRITE_FIELDS.value
            self._write_data.floatArray = write._float_arr
            self._write_data.intArray = write._int_arr
            self._read_array = read._float_arr
            self._write_array = write._float_arr
            self._write_count = write._float_arr.num
            _ = (space._bodies_to_check, space._locked)
            # For compiled sub-steps: the C functions' and data's addresses, and int32 views of
            # the buffers' headers (num, max, then the array's address as two halves).
            functions = (lib.cpSpaceStep, lib.cpSpaceEachBody)
            targets = (space._space, self._set, self._write_data, self._get, self._read_data)
            self.pointers = np.array(
                [int(ffi.cast("uintptr_t", ffi.addressof(lib, f.__name__))) for f in functions]
                + [int(ffi.cast("uintptr_t", target)) for target in targets],
                dtype=np.uintp,
            )
            self.read_head = np.frombuffer(ffi.buffer(read._float_arr, 16), dtype=np.int32)
            self.write_head = np.frombuffer(ffi.buffer(write._float_arr, 16), dtype=np.int32)
            self.fast = True
        except (ImportError, AttributeError):  # pragma: no cover - another pymunk build
            self.fast = False

    def read(self, buffer: pymunk_batch.Buffer) -> np.ndarray:
        """Every body's (position, velocity) as complex ``[bodies, 2]``, in pymunk's order.

        The result is a view of ``buffer`` and changes on the next read.
        """
        if not self.fast:
            buffer.clear()
            pymunk_batch.get_space_bodies(self.space, _READ_FIELDS, buffer)
            return np.frombuffer(buffer.float_buf(), dtype=np.complex128).reshape(-1, 2)
        array = self._read_array
        array.num = 0
        self._each_body(self._space_ptr, self._get, self._read_data)
        # pymunk reuses its array unless it had to grow; keep a numpy view of it until then.
        if self._view is None or array.arr != self._view_ptr or array.num != self._view_num:
            self._view = np.frombuffer(buffer.float_buf(), dtype=np.complex128).reshape(-1, 2)
            self._view_ptr, self._view_num = array.arr, array.num
        return self._view

    def write(self, buffer: pymunk_batch.Buffer) -> None:
        """Set every body's velocity and force from ``buffer``."""
        if self.fast:
            self._write_array.num = 0
            self._each_body(self._space_ptr, self._set, self._write_data)
            self._write_array.num = self._write_count
        else:
            pymunk_batch.set_space_bodies(self.space, _WRITE_FIELDS, buffer)

    def step(self, dt: float) -> None:
        """``space.step(dt)``."""
        space = self.space
        # The world never adds or removes bodies inside callbacks, so only a changed body (mass,
        # type) needs pymunk's own step, which validates it first.
        if not self.fast or space._bodies_to_check:
            space.step(dt)
            return
        space._locked = True
        try:
            self._space_step(self._space_ptr, dt)
        finally:
            space._locked = False
