"""How a multi-process vector env's parent talks to the shares of sub-envs it spreads over cores.

Two choices make worker processes pay off on a small machine:

- **The parent steps one share itself** (:class:`InProcessShare`): with ``W`` shares only ``W - 1``
  worker processes start, so on ``W`` cores no core idles while the parent waits.
- **A waiting process polls before it blocks** (:func:`receive`): a core that goes to sleep takes
  1-3 ms to wake on a virtual machine (measured on the project's 2-core VM), more than a 20-human
  share of 8 sub-envs spends on a step's forecasts. Polling for up to ``spin_s`` keeps it awake
  between steps; past that it blocks, so an idle vector env does not keep a core busy.
- **A worker does the work it can do early right after its reply** (``idle`` of :func:`serve`),
  while the parent concatenates the shares' results and runs its policy: the batched vector env
  runs its next step's autoresets there. The parent does not: a 20-human reset costs several
  times what the parent usually waits for a worker, so its own share resets in the step. Measured
  on the 2-core VM, 16 x 20 humans, paired against resetting in the step: the worker's early
  resets 1.055x (plain stepping) and 1.07x (2 ms of policy per step); the parent's as well 1.00x
  and 1.04x in the same runs.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import os
import pickle
import time
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any, Protocol

#: Default polling window [s] of a waiting process, when every process can have its own core.
SPIN_S = 0.02


class Link(Protocol):
    """What the parent needs of a share: the methods of a ``multiprocessing`` connection."""

    def send(self, obj: Any) -> None: ...  # noqa: D102

    def recv(self) -> Any: ...  # noqa: D102

    def poll(self, timeout: float | None = 0.0) -> bool: ...  # noqa: D102

    def close(self) -> None: ...  # noqa: D102


def usable_cores() -> int:
    """Cores this process may run on (its affinity where the OS tells it, else the CPU count)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def default_spin(processes: int) -> float:
    """Polling window [s] for ``processes`` busy processes: :data:`SPIN_S` if each has a core."""
    return SPIN_S if processes <= usable_cores() else 0.0


def check_spin(spin_s: float | None, processes: int) -> float:
    """``spin_s``, or :func:`default_spin` when None.

    Raises:
        ValueError: ``spin_s`` negative or not finite.
    """
    if spin_s is None:
        return default_spin(processes)
    if not 0.0 <= spin_s < float("inf"):
        raise ValueError(f"spin_s must be a finite number of seconds >= 0, got {spin_s}")
    return float(spin_s)


def receive(link: Link, spin_s: float) -> Any:
    """The next message from ``link``, polling for up to ``spin_s`` [s] before blocking."""
    if spin_s > 0.0 and not link.poll():
        deadline = time.perf_counter() + spin_s
        while not link.poll() and time.perf_counter() < deadline:
            pass
    return link.recv()


def portable(error: Exception) -> Exception:
    """``error`` itself if it pickles, else a RuntimeError with its type and message."""
    try:
        pickle.loads(pickle.dumps(error))
    except Exception:
        return RuntimeError(f"{type(error).__name__}: {error}")
    return error


class InProcessShare:
    """A share stepped in the parent process, behind the ``send``/``recv``/``poll`` of a link.

    ``send`` keeps a ``(command, payload)`` message; ``recv`` runs the oldest one with
    ``answer(command, payload)`` and returns what a worker would send back: ``("ok", result)``
    or ``("error", exception)``. A parent that sends to every share before it receives from any
    therefore steps this share while the worker processes step theirs.

    Args:
        answer: Runs one command on the share and returns the result.
        close: Releases the share (called by :meth:`close`).
    """

    def __init__(
        self, answer: Callable[[str, Any], Any], close: Callable[[], None] | None = None
    ) -> None:
        self._answer = answer
        self._close = close
        self._pending: deque[tuple[str, Any]] = deque()

    def send(self, obj: Any) -> None:
        """Keep the message ``(command, payload)`` until :meth:`recv`."""
        self._pending.append(obj)

    def poll(self, timeout: float | None = 0.0) -> bool:
        """Whether a message waits to be answered."""
        return bool(self._pending)

    def recv(self) -> tuple[str, Any]:
        """Answer the oldest message.

        Raises:
            EOFError: Nothing was sent (as a connection whose other end is gone).
        """
        if not self._pending:
            raise EOFError("no command was sent to the in-process share")
        command, payload = self._pending.popleft()
        try:
            return "ok", self._answer(command, payload)
        except Exception as error:
            return "error", error

    def close(self) -> None:
        """Drop waiting messages and release the share (safe to call twice)."""
        self._pending.clear()
        if self._close is not None:
            close, self._close = self._close, None
            close()


def serve(
    connection: Link,
    build: Callable[[], Any],
    answer: Callable[[Any, str, Any], Any],
    spin_s: float,
    hello: Callable[[Any], Any] = lambda share: None,
    idle: Callable[[Any], None] | None = None,
) -> None:
    """A worker process's loop: build its share, then answer commands until ``close``.

    Sends ``("ok", hello(share))`` once built (or the build's error, then returns), and then one
    ``("ok", answer(share, command, payload))`` or ``("error", exception)`` per command: a failed
    command leaves the worker serving, as an in-process vector env stays usable after one.
    ``idle(share)``, if given, runs after each reply, before the wait for the next command (it
    must keep its own errors for the next command).
    """
    import torch

    torch.set_num_threads(1)
    try:
        share = build()
    except Exception as error:
        connection.send(("error", portable(error)))
        connection.close()
        return
    connection.send(("ok", hello(share)))
    try:
        while True:
            command, payload = receive(connection, spin_s)
            if command == "close":
                connection.send(("ok", None))
                break
            try:
                reply = ("ok", answer(share, command, payload))
            except Exception as error:
                reply = ("error", portable(error))
            connection.send(reply)
            if idle is not None:
                idle(share)
    except (EOFError, KeyboardInterrupt):  # the parent went away
        pass
    finally:
        share.close()
        connection.close()


class SharePool:
    """The links of a vector env's parent to its shares, and the worker processes behind them.

    Args:
        sizes: Sub-envs per share.
        first: Share 0, built in this process: it is stepped here (through an
            :class:`InProcessShare`) when ``local_share``, else closed (it only gave the spaces).
        answer: ``answer(share, command, payload)``, as the workers run it.
        worker: A worker process's target, ``worker(connection, size, spin_s, *worker_args)``.
        worker_args: The target's further arguments.
        context: multiprocessing start method.
        local_share: Step share 0 in this process.
        spin_s: Polling window [s] of waiting processes (None: :func:`default_spin`).
        name: The vector env's class name, for error messages.

    Raises:
        ValueError: A bad ``spin_s``.
        Exception: What building a share raised in a worker (after stopping them all).
    """

    def __init__(
        self,
        sizes: list[int],
        first: Any,
        answer: Callable[[Any, str, Any], Any],
        worker: Callable[..., None],
        worker_args: tuple[Any, ...],
        *,
        context: str,
        local_share: bool,
        spin_s: float | None,
        name: str,
    ) -> None:
        self.spin_s = check_spin(spin_s, len(sizes) + (0 if local_share else 1))
        self.name = name
        self.links: list[Link] = []
        self.processes: list[Any] = []
        if local_share:
            self.links.append(InProcessShare(functools.partial(answer, first), first.close))
        else:
            first.close()
        ctx: Any = mp.get_context(context)
        for size in sizes[len(self.links) :]:
            parent, child = ctx.Pipe()
            process = ctx.Process(
                target=worker, args=(child, size, self.spin_s, *worker_args), daemon=True
            )
            process.start()
            child.close()
            self.links.append(parent)
            self.processes.append(process)
        try:
            self.gather(range(len(self.links) - len(self.processes), len(self.links)))
        except Exception:
            self.close()  # a bad config fails in every worker: raise the first one's error
            raise

    def send(self, share: int, message: tuple[str, Any]) -> None:
        """Send ``(command, payload)`` to ``share``.

        Raises:
            RuntimeError: Its worker process died.
        """
        try:
            self.links[share].send(message)
        except (BrokenPipeError, ConnectionResetError, EOFError) as error:
            raise RuntimeError(f"{self.name} worker for share {share} died") from error

    def gather(self, shares: Iterable[int] | None = None) -> list[Any]:
        """Each share's answer, in share order; the first failure raised once all answered.

        Raises:
            RuntimeError: A worker process died.
            Exception: What the first failed command raised.
        """
        indices = range(len(self.links)) if shares is None else shares
        results, failures = [], []
        for w in indices:
            try:
                status, payload = receive(self.links[w], self.spin_s)
            except (EOFError, ConnectionResetError) as error:
                raise RuntimeError(f"{self.name} worker for share {w} died") from error
            if status != "ok":
                failures.append(payload)
            results.append(payload)
        if failures:  # every share has answered, so the links stay in step
            raise failures[0]
        return results

    def close(self) -> None:
        """Stop the workers and close the in-process share (safe to call twice)."""
        for link in self.links:
            if not isinstance(link, InProcessShare):
                try:
                    link.send(("close", None))
                    link.recv()
                except (BrokenPipeError, EOFError, OSError):
                    pass
            link.close()
        for process in self.processes:
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
        self.processes = []
