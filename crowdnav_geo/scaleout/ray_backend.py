"""The ``ray`` backend: each trial a Ray core task with ``num_cpus=1``.

A task on the driver's node works in place (staging folder, then rename). A task on another node
works in that node's temp dir and sends its files back; the driver writes them into the output
folder. So the output folders live on the driver's machine and the nodes need no shared file
system, only the project, the same library versions and the data (``CROWDGEO_DATA``).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from crowdnav_geo.errors import MissingDependencyError
from crowdnav_geo.scaleout.trial import (
    Trial,
    TrialOutcome,
    extend_sys_path,
    run_in_place,
    run_packed,
    unpack,
)


def require_ray() -> Any:
    """The ``ray`` module, or MissingDependencyError naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise MissingDependencyError(
            'the ray backend needs Ray: pip install "crowdnav-geo[ray]"'
        ) from None
    return ray


def _task(
    trial: Trial, driver_node: str | None, path: list[str], rerun: bool
) -> tuple[TrialOutcome, dict[str, bytes]]:
    import ray

    extend_sys_path(path)
    if driver_node is not None and ray.get_runtime_context().get_node_id() == driver_node:
        return run_in_place(trial, rerun), {}
    return run_packed(trial)


def connect(address: str | None, jobs: int | None) -> bool:
    """Connect to Ray unless connected already; return whether this call connected.

    Args:
        address: None starts a local instance with ``jobs`` CPUs (default: every core);
            ``"auto"`` joins the cluster of this machine; ``"ray://host:10001"`` connects as a
            client; ``"host:6379"`` joins that cluster.
        jobs: CPUs of a local instance.
    """
    ray = require_ray()
    if ray.is_initialized():
        return False
    if address is None:
        start_local(jobs or os.cpu_count() or 1)
    else:
        ray.init(address=address)
    return True


def start_local(num_cpus: int, attempts: int = 3, **init_kwargs: Any) -> None:
    """Start a local Ray instance with ``num_cpus`` CPUs; retry a start that timed out.

    Always a new instance (``address="local"``), even where ``ray start`` left a cluster behind.
    Trials run at the caller's priority (Ray lowers its workers' by ``nice 15`` by default, which
    starves them on a machine busy with other work). Ray gives its processes 30 s to register; on
    a loaded machine a start can miss that, and a second try usually succeeds.
    """
    ray = require_ray()
    init_kwargs.setdefault("_system_config", {"worker_niceness": 0})
    for attempt in range(1, attempts + 1):
        try:
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, **init_kwargs)
            return
        except Exception as error:
            ray.shutdown()
            if attempt == attempts or "timed out during startup" not in str(error):
                raise


def run_ray(
    trials: Sequence[Trial],
    address: str | None,
    jobs: int | None,
    rerun: bool,
    retries: int,
    on_outcome: Callable[[TrialOutcome], None],
) -> None:
    """Run ``trials`` as Ray tasks (at most ``jobs`` in flight when given); report each outcome.

    Args:
        trials: The unfinished trials.
        address: Where Ray runs (see :func:`connect`).
        jobs: CPUs of a local instance; with an ``address``, the most trials in flight.
        rerun: Replace finished output folders.
        retries: Ray's ``max_retries``: reruns of a trial whose worker process or node died.
        on_outcome: Called in the driver with each outcome as it arrives.
    """
    ray = require_ray()
    connected = connect(address, jobs)
    try:
        client = ray.util.client.ray.is_connected()
        driver_node = None if client else ray.get_runtime_context().get_node_id()
        task = ray.remote(num_cpus=1, max_retries=retries)(_task)
        limit = len(trials) if address is None or jobs is None else jobs
        pending = list(trials)
        in_flight: dict[Any, tuple[Trial, float]] = {}
        while pending or in_flight:
            while pending and len(in_flight) < limit:
                trial = pending.pop(0)
                ref = task.remote(trial, driver_node, list(sys.path), rerun)
                in_flight[ref] = (trial, time.perf_counter())
            ready, _ = ray.wait(list(in_flight), num_returns=1)
            trial, start = in_flight.pop(ready[0])
            try:
                outcome, files = ray.get(ready[0])
                if files and outcome.status == "done":
                    unpack(trial, files, rerun)
            except Exception as error:  # a dead worker or node, or a failed write here
                outcome = TrialOutcome(
                    trial.key,
                    "failed",
                    str(trial.path),
                    seconds=time.perf_counter() - start,
                    error=f"trial {trial.key!r}: {type(error).__name__}: {error}",
                )
            on_outcome(outcome)
    finally:
        if connected:
            ray.shutdown()
