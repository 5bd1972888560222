"""One unit of work of a sweep, and how it is run so that its folder appears atomically.

A :class:`Trial` names an importable function and its JSON-able keyword arguments. The runner
calls ``func(**kwargs, output_dir=<staging folder>)`` in a staging folder beside the final one
(``<parent>/.<name>.partial``). The function writes everything there, ``card.json`` last; when it
returns, the runner renames the staging folder onto ``output_dir``. So ``output_dir`` either does
not exist or holds a finished trial, and a trial is finished exactly when
``output_dir/card.json`` exists. An interrupted trial leaves its staging folder behind, so a
function that keeps resumable state there (the forecaster's ``last.pt``) picks up where it
stopped.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import shutil
import socket
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from crowdnav_geo.errors import ConfigError, CrowdGeoError

CARD_FILE = "card.json"
Status = Literal["done", "skipped", "failed"]


class TrialError(CrowdGeoError, RuntimeError):
    """One or more trials of a sweep failed; ``outcomes`` holds every trial's outcome."""

    def __init__(self, message: str, outcomes: Sequence[TrialOutcome]) -> None:
        super().__init__(message)
        self.outcomes = list(outcomes)


@dataclass(frozen=True)
class Trial:
    """One unit of work: ``func(**kwargs, output_dir=...)`` writing one folder.

    Attributes:
        key: Unique id within a sweep, e.g. ``"eth/complete-inverse/seed1"``.
        func: ``"package.module:function"``, importable on every node.
        kwargs: JSON-able keyword arguments of ``func`` (``output_dir`` is added by the runner).
        output_dir: The folder the trial produces; finished when ``output_dir/card.json`` exists.
    """

    key: str
    func: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    output_dir: str = ""

    def __post_init__(self) -> None:
        if not self.key:
            raise ConfigError("Trial.key must be a non-empty string")
        module, _, name = self.func.partition(":")
        if not module or not name:
            raise ConfigError(
                f"trial {self.key!r}: func {self.func!r} must read 'package.module:function'"
            )
        if not self.output_dir:
            raise ConfigError(f"trial {self.key!r}: output_dir is empty")
        if "output_dir" in self.kwargs:
            raise ConfigError(
                f"trial {self.key!r}: kwargs must not hold 'output_dir' (the runner passes it)"
            )
        try:
            json.dumps(dict(self.kwargs), allow_nan=False)
        except (TypeError, ValueError) as error:
            raise ConfigError(f"trial {self.key!r}: kwargs are not JSON-able: {error}") from None

    @property
    def path(self) -> Path:
        """``output_dir`` as an absolute path."""
        return Path(self.output_dir).absolute()

    @property
    def staging(self) -> Path:
        """The folder the trial is written in before it is renamed onto :attr:`path`."""
        return self.path.parent / f".{self.path.name}.partial"

    @property
    def finished(self) -> bool:
        """Whether ``output_dir/card.json`` exists (on this machine)."""
        return (self.path / CARD_FILE).is_file()


@dataclass
class TrialOutcome:
    """What became of one trial.

    Attributes:
        key: The trial's key.
        status: ``done`` (ran now), ``skipped`` (was finished before) or ``failed``.
        output_dir: The trial's folder (absolute).
        result: What ``func`` returned (``done``) or the existing card (``skipped``).
        seconds: Wall time of the trial's function [s] (0 when skipped).
        host: Host name of the machine that ran it.
        error: The traceback or the reason (``failed``), else None.
    """

    key: str
    status: Status
    output_dir: str
    result: Any = None
    seconds: float = 0.0
    host: str = ""
    error: str | None = None


def validate_trials(trials: Sequence[Trial]) -> None:
    """Raise ConfigError if two trials share a key or an output folder."""
    for attribute in ("key", "path"):
        seen: dict[Any, str] = {}
        for trial in trials:
            value = getattr(trial, attribute)
            if value in seen:
                raise ConfigError(
                    f"trials {seen[value]!r} and {trial.key!r} share the same {attribute} {value}"
                )
            seen[value] = trial.key


def resolve_func(spec: str) -> Callable[..., Any]:
    """Import ``"package.module:function"``.

    Raises:
        ConfigError: The module or the attribute cannot be found, or it is not callable.
    """
    module_name, _, attribute = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ConfigError(f"trial func {spec!r}: cannot import {module_name!r}: {error}") from None
    func = getattr(module, attribute, None)
    if not callable(func):
        raise ConfigError(f"trial func {spec!r}: {module_name} has no function {attribute!r}")
    return func


def read_card(folder: Path) -> Any:
    """The JSON card in ``folder``."""
    return json.loads((folder / CARD_FILE).read_text(encoding="utf-8"))


def _limit_threads() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)


def _run_func(trial: Trial, folder: Path) -> Any:
    """Call the trial's function in ``folder``; check that it wrote its card."""
    _limit_threads()
    folder.mkdir(parents=True, exist_ok=True)
    result = resolve_func(trial.func)(**dict(trial.kwargs), output_dir=str(folder))
    if not (folder / CARD_FILE).is_file():
        raise CrowdGeoError(
            f"trial {trial.key!r}: {trial.func} returned without writing {CARD_FILE} "
            f"in the output_dir it was given"
        )
    return result


def adopt_unfinished(trial: Trial) -> None:
    """Move a final folder without a card (written by a non-atomic run) to the staging folder.

    So its resumable state is used, and the final folder only ever appears finished.
    """
    if trial.path.is_dir() and not trial.finished and not trial.staging.exists():
        os.replace(trial.path, trial.staging)


def promote(trial: Trial, rerun: bool = False) -> None:
    """Rename the staging folder onto ``output_dir`` (replacing a finished one when ``rerun``)."""
    final = trial.path
    if final.exists():
        if not rerun and trial.finished:
            raise CrowdGeoError(f"trial {trial.key!r}: {final} was finished by someone else")
        old = final.parent / f".{final.name}.old"
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
        os.replace(trial.staging, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(trial.staging, final)


def _failure(trial: Trial, start: float, error: str) -> TrialOutcome:
    return TrialOutcome(
        trial.key,
        "failed",
        str(trial.path),
        seconds=time.perf_counter() - start,
        host=socket.gethostname(),
        error=error,
    )


def run_in_place(trial: Trial, rerun: bool = False) -> TrialOutcome:
    """Run ``trial`` in its staging folder and rename it onto ``output_dir`` (same machine).

    Exceptions of the trial's function become a ``failed`` outcome carrying the traceback.
    """
    start = time.perf_counter()
    try:
        adopt_unfinished(trial)
        if rerun and trial.staging.exists() and (trial.staging / CARD_FILE).exists():
            shutil.rmtree(trial.staging)  # a stale finished copy must not pass for this run
        result = _run_func(trial, trial.staging)
        promote(trial, rerun)
    except Exception:
        return _failure(trial, start, traceback.format_exc())
    return TrialOutcome(
        trial.key,
        "done",
        str(trial.path),
        result,
        time.perf_counter() - start,
        socket.gethostname(),
    )


def run_packed(trial: Trial) -> tuple[TrialOutcome, dict[str, bytes]]:
    """Run ``trial`` in a folder of this machine's temp dir; return its files to the caller.

    For a node that does not share the caller's file system: the caller writes the files with
    :func:`unpack` and renames them into place. The node's folder persists until the trial
    succeeds, so a retry on the same node resumes.
    """
    start = time.perf_counter()
    digest = hashlib.sha1(f"{socket.gethostname()}:{trial.path}".encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "crowdgeo-trials" / digest
    try:
        result = _run_func(trial, folder)
        files = {
            str(path.relative_to(folder)): path.read_bytes()
            for path in sorted(folder.rglob("*"))
            if path.is_file()
        }
    except Exception:
        return _failure(trial, start, traceback.format_exc()), {}
    shutil.rmtree(folder, ignore_errors=True)
    outcome = TrialOutcome(
        trial.key,
        "done",
        str(trial.path),
        result,
        time.perf_counter() - start,
        socket.gethostname(),
    )
    return outcome, files


def unpack(trial: Trial, files: Mapping[str, bytes], rerun: bool = False) -> None:
    """Write ``files`` (from :func:`run_packed`) into a fresh staging folder, then promote it."""
    shutil.rmtree(trial.staging, ignore_errors=True)
    for name, data in files.items():
        path = trial.staging / name
        if not path.resolve().is_relative_to(trial.staging.resolve()):
            raise CrowdGeoError(f"trial {trial.key!r}: file {name!r} lies outside its folder")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    if not (trial.staging / CARD_FILE).is_file():
        raise CrowdGeoError(f"trial {trial.key!r}: the node sent back no {CARD_FILE}")
    promote(trial, rerun)


def extend_sys_path(entries: Sequence[str]) -> None:
    """Append the caller's ``sys.path`` entries this process lacks (modules outside packages)."""
    sys.path.extend(e for e in entries if e not in sys.path)
