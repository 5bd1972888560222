"""The ``local`` backend: every trial in its own process, ``jobs`` at a time, no Ray.

One process per trial (forked from a forkserver that has torch imported, so a start costs
milliseconds, not an import) isolates trials: a trial that crashes its process, even by SIGKILL,
fails alone and the sweep goes on with the others.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import sys
import time
import types
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

from crowdnav_geo.scaleout.trial import Trial, TrialOutcome, extend_sys_path, run_in_place


def _child(
    trial: Trial, path: list[str], env: dict[str, str], rerun: bool, connection: Connection
) -> None:
    # the forkserver's environment dates from its start: use the caller's current one
    os.environ.clear()
    os.environ.update(env)
    extend_sys_path(path)
    connection.send(run_in_place(trial, rerun))
    connection.close()


#: Imported once by the forkserver, so that no trial pays for them (torch._dynamo: the first
#: optimizer imports it, several seconds).
PRELOAD = ("crowdnav_geo.scaleout.trial", "torch", "torch._dynamo")


def _context(trials: Sequence[Trial]) -> Any:
    if "forkserver" in mp.get_all_start_methods():
        context = mp.get_context("forkserver")
        modules = dict.fromkeys([*PRELOAD, *(t.func.partition(":")[0] for t in trials)])
        context.set_forkserver_preload(list(modules))  # a module that fails to import is skipped
        return context
    return mp.get_context("spawn")


@contextlib.contextmanager
def _without_main_module() -> Iterator[None]:
    """Hide ``__main__`` while starting a child, so the child does not import the caller's script.

    multiprocessing re-imports the parent's main script in each child; that fails for stdin or a
    notebook and reruns a script without a ``__main__`` guard. The trial needs none of it.
    """
    main = sys.modules["__main__"]
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        yield
    finally:
        sys.modules["__main__"] = main


def _died(trial: Trial, process: BaseProcess, start: float) -> TrialOutcome:
    code = process.exitcode
    if code is not None and code < 0:
        reason = f"its process was killed by {signal.Signals(-code).name}"
    else:
        reason = f"its process exited with code {code} before reporting"
    return TrialOutcome(
        trial.key,
        "failed",
        str(trial.path),
        seconds=time.perf_counter() - start,
        error=f"trial {trial.key!r}: {reason}",
    )


def run_local(
    trials: Sequence[Trial],
    jobs: int | None,
    rerun: bool,
    on_outcome: Callable[[TrialOutcome], None],
) -> None:
    """Run ``trials`` in at most ``jobs`` processes (default: every core); report each outcome."""
    jobs = jobs or os.cpu_count() or 1
    context = _context(trials)
    queue = deque(trials)
    running: dict[Connection, tuple[Trial, BaseProcess, float]] = {}
    try:
        while queue or running:
            while queue and len(running) < jobs:
                trial = queue.popleft()
                receiver, sender = context.Pipe(duplex=False)
                process = context.Process(
                    target=_child,
                    args=(trial, list(sys.path), dict(os.environ), rerun, sender),
                    name=f"trial {trial.key}",
                )
                with _without_main_module():
                    process.start()
                sender.close()
                running[receiver] = (trial, process, time.perf_counter())
            for ready in wait(list(running)):
                assert isinstance(ready, Connection)
                trial, process, start = running.pop(ready)
                try:
                    outcome = ready.recv()
                except EOFError:
                    process.join()
                    outcome = _died(trial, process, start)
                else:
                    process.join()
                ready.close()
                on_outcome(outcome)
    finally:  # interrupted: stop the running trials; their staging folders stay for a resume
        for _, process, _ in running.values():
            process.terminate()
        for _, process, _ in running.values():
            process.join()
