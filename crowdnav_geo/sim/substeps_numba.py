"""Consecutive physics sub-steps of a social-force crowd in one compiled call (optional: numba).

At a few bodies a sub-step's Python glue (the force kernel's call, the batch write, pymunk's step,
the batch read, the speed check) costs several times the physics. This runs ``count`` sub-steps in
one call, calling the same pymunk 7 C functions as :class:`~crowdnav_geo.sim.world.World` through
their addresses, with the same social-force kernel, so states, forces and contacts are
bit-identical to the Python loop (``tests/sim/test_substeps_numba.py``). It stops early, after the
sub-step concerned, when a history frame falls due or a body is faster than the world allows;
the caller handles those in Python. :func:`load_substeps_kernel` returns None without numba.
"""

from __future__ import annotations

import ctypes
import hashlib
import marshal
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from crowdnav_geo.compiled import compile_kernel

#: Bits of the returned flags: a frame is due; a body is too fast (speeds not yet limited).
FRAME_DUE, TOO_FAST = 1, 2
#: Rows of ``pointers``: pymunk's ``cpSpaceStep`` and ``cpSpaceEachBody``, the space, the batched
#: setter and its data, the batched getter and its data (addresses).
STEP, EACH, SPACE, SET_FUNC, SET_DATA, GET_FUNC, GET_DATA = range(7)

# The compiled force kernel and the two C calls; set by :func:`load_substeps_kernel`.
_force: Any = None
_call_step: Any = None
_call_each: Any = None


def _intrinsics() -> tuple[Any, Any]:
    """Numba intrinsics that call a C function given its address (an integer)."""
    from llvmlite import ir
    from numba import types
    from numba.core.extending import intrinsic

    address = ir.IntType(8 * ctypes.sizeof(ctypes.c_void_p))  # a pointer-sized integer

    @intrinsic
    def call_step(typingctx: Any, function: Any, space: Any, dt: Any) -> Any:
        signature = types.void(types.uintp, types.uintp, types.float64)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            kind = ir.FunctionType(ir.VoidType(), [address, ir.DoubleType()])
            builder.call(builder.inttoptr(args[0], kind.as_pointer()), [args[1], args[2]])
            return context.get_dummy_value()

        return signature, codegen

    @intrinsic
    def call_each(typingctx: Any, function: Any, space: Any, func: Any, data: Any) -> Any:
        signature = types.void(types.uintp, types.uintp, types.uintp, types.uintp)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            kind = ir.FunctionType(ir.VoidType(), [address, address, address])
            builder.call(builder.inttoptr(args[0], kind.as_pointer()), list(args[1:]))
            return context.get_dummy_value()

        return signature, codegen

    return call_step, call_each


def _make_substeps(force_version: str) -> Callable[..., Any]:
    """The sub-step loop; ``force_version`` identifies the force kernel's code.

    numba keys its disk cache on a function's own code and the values it closes over, not on the
    functions it calls: the version string makes an edited force kernel recompile this loop.
    """

    def substeps(
        pointers: np.ndarray,
        write_head: np.ndarray,
        write_count: int,
        write_rows: np.ndarray,
        read_head: np.ndarray,
        read_rows: np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray,
        previous: np.ndarray,
        command: np.ndarray,
        forces: np.ndarray,
        force_args: tuple[Any, ...],
        first: int,
        count: int,
        per_force: int,
        done_before: int,
        dt: float,
        clock: np.ndarray,
        next_frame: float,
        eps: float,
        max_speed_sq: float,
    ) -> tuple[int, int]:
        """Run up to ``count`` sub-steps; return ``(sub-steps run, flags)``.

        ``positions``, ``velocities`` (complex ``[rows]``) and ``forces`` are updated in place,
        and ``previous`` holds the positions before the last sub-step. Flags: :data:`FRAME_DUE`
        and :data:`TOO_FAST` bits, or -1 if pymunk moved its read array (that sub-step was
        stepped and read but not copied out).
        """
        if not force_version:  # never; ties numba's cache entry to the force kernel's version
            return 0, -1
        targets, speeds, goals, max_speeds, strength = force_args[:5]
        contact, bodies, valid, wall_start, wall_along, wall_len_sq, params = force_args[5:]
        n = positions.shape[0]
        r = command.shape[0]
        read_num, address_low, address_high = read_head[0], read_head[2], read_head[3]
        for i in range(count):
            if (first + i) % per_force == 0:
                _force(
                    positions[r:],
                    velocities[r:],
                    targets,
                    speeds,
                    goals,
                    max_speeds,
                    positions,
                    velocities,
                    strength,
                    contact,
                    bodies,
                    valid,
                    wall_start,
                    wall_along,
                    wall_len_sq,
                    params,
                    forces[r:],
                )
            velocities[:r] = command
            write_rows[:n, 0] = velocities
            write_rows[:n, 1] = forces
            write_head[0] = 0
            _call_each(pointers[EACH], pointers[SPACE], pointers[SET_FUNC], pointers[SET_DATA])
            write_head[0] = write_count
            time = (done_before + i + 1) * dt
            clock[0] = time
            _call_step(pointers[STEP], pointers[SPACE], dt)
            read_head[0] = 0
            _call_each(pointers[EACH], pointers[SPACE], pointers[GET_FUNC], pointers[GET_DATA])
            moved = read_head[2] != address_low or read_head[3] != address_high
            if moved or read_head[0] != read_num:  # pymunk reallocated its array: do not copy
                return i + 1, -1
            previous[:] = positions
            flags = 0
            for j in range(n):
                positions[j] = read_rows[j, 0]
                v = read_rows[j, 1]
                velocities[j] = v
                if v.real * v.real + v.imag * v.imag > max_speed_sq:
                    flags |= TOO_FAST
            if next_frame <= time + eps:
                flags |= FRAME_DUE
            if flags:
                return i + 1, flags
        return count, 0

    return substeps


@cache
def load_substeps_kernel() -> Callable[..., Any] | None:
    """The compiled sub-step loop (compiled on first use, cached on disk), or None without numba."""
    from crowdnav_geo.crowd.social_force_numba import load_kernel  # (crowd imports the world)

    global _force, _call_step, _call_each  # what the loop calls, bound before it is compiled
    _force = load_kernel()
    if _force is None:
        return None
    try:
        _call_step, _call_each = _intrinsics()
    except ImportError:  # pragma: no cover - numba without llvmlite's ir
        return None
    version = hashlib.sha256(marshal.dumps(_force.py_func.__code__)).hexdigest()
    return compile_kernel(_make_substeps(version), "sub-step loop")
