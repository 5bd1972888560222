"""``run_trials``: run a sweep's unfinished trials on the local machine or a Ray cluster."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Literal

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.scaleout.trial import Trial, TrialError, TrialOutcome, read_card, validate_trials

Backend = Literal["local", "ray"]
BACKENDS: tuple[Backend, ...] = ("local", "ray")


def run_trials(
    trials: Sequence[Trial],
    backend: Backend = "local",
    address: str | None = None,
    jobs: int | None = None,
    progress: bool = True,
    *,
    rerun: bool = False,
    retries: int = 0,
    on_done: Callable[[TrialOutcome], None] | None = None,
    raise_on_failure: bool = True,
) -> list[TrialOutcome]:
    """Run every trial whose ``output_dir/card.json`` is missing; skip the others.

    Each trial runs in its own process with 1 CPU and ``torch.set_num_threads(1)``. An
    interrupted sweep, run again, skips the finished trials and resumes the others from their
    staging folders (see :mod:`crowdnav_geo.scaleout.trial`).

    Args:
        trials: The sweep (unique keys and output folders).
        backend: ``local`` (processes on this machine, no Ray) or ``ray`` (Ray tasks).
        address: Ray only: None starts a local Ray instance; ``"auto"``, ``"host:port"`` or
            ``"ray://host:10001"`` joins a running cluster.
        jobs: ``local``: processes at once (default: every core). ``ray``: CPUs of the local
            instance (default: every core), or the most trials in flight on a cluster.
        progress: Show a progress bar.
        rerun: Run finished trials again, replacing their folders when they finish.
        retries: Ray only: reruns of a trial whose worker process or node died.
        on_done: Called in this process with each finished or failed trial's outcome, as it
            arrives (e.g. to re-render a table).
        raise_on_failure: Raise TrialError after the sweep if a trial failed.

    Returns:
        One outcome per trial, in the order of ``trials``.

    Raises:
        ConfigError: An unknown backend, ``jobs < 1``, an address with the local backend, or two
            trials sharing a key or a folder.
        TrialError: A trial failed (after every other trial ran), if ``raise_on_failure``.
        MissingDependencyError: The ray backend without Ray installed.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if jobs is not None and jobs < 1:
        raise ConfigError(f"jobs must be >= 1, got {jobs}")
    if backend == "local" and address is not None:
        raise ConfigError("an address needs the ray backend (--backend ray)")
    validate_trials(trials)
    # absolute folders: a worker process (or node) may have another working directory
    trials = [replace(t, output_dir=str(t.path)) for t in trials]
    outcomes: dict[str, TrialOutcome] = {}
    todo: list[Trial] = []
    for trial in trials:
        if trial.finished and not rerun:
            outcomes[trial.key] = TrialOutcome(
                trial.key, "skipped", str(trial.path), read_card(trial.path)
            )
        else:
            todo.append(trial)
    from tqdm.auto import tqdm

    bar = tqdm(
        total=len(trials), initial=len(outcomes), desc="trials", unit="trial", disable=not progress
    )

    def record(outcome: TrialOutcome) -> None:
        outcomes[outcome.key] = outcome
        bar.update(1)
        bar.set_postfix_str(f"{outcome.status} {outcome.key}")
        if outcome.status == "failed" and progress:
            bar.write(f"trial {outcome.key} failed:\n{outcome.error}")
        if on_done is not None:
            on_done(outcome)

    try:
        if todo and backend == "local":
            from crowdnav_geo.scaleout.local import run_local

            run_local(todo, jobs, rerun, record)
        elif todo:
            from crowdnav_geo.scaleout.ray_backend import run_ray

            run_ray(todo, address, jobs, rerun, retries, record)
    finally:
        bar.close()
    ordered = [outcomes[t.key] for t in trials]
    failed = [o for o in ordered if o.status == "failed"]
    if failed and raise_on_failure:
        keys = ", ".join(o.key for o in failed)
        raise TrialError(
            f"{len(failed)} of {len(trials)} trials failed ({keys}); run the sweep again to "
            f"retry them (finished trials are skipped). First error:\n{failed[0].error}",
            ordered,
        )
    return ordered
