"""Trial functions of the scale-out tests (imported by worker processes by module name)."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any


def _count(counter_dir: str, key: str) -> int:
    """Append one line to ``counter_dir/<key>.runs``; return how many runs that makes."""
    path = Path(counter_dir) / f"{key}.runs"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8") as handle:
        handle.write(f"{os.getpid()}\n")
    return len(path.read_text(encoding="utf-8").splitlines())


def square(
    value: int, counter_dir: str, output_dir: str, fail: str | None = None
) -> dict[str, Any]:
    """Write ``part.txt``, then (``fail`` on the first run) die or raise, else the card.

    ``fail``: ``"sigkill"`` kills this process, ``"raise"`` raises; only on the first run.
    """
    runs = _count(counter_dir, f"square{value}")
    folder = Path(output_dir)
    (folder / "part.txt").write_text(f"{value} run {runs}\n", encoding="utf-8")
    if fail is not None and runs == 1:
        if fail == "sigkill":
            os.kill(os.getpid(), signal.SIGKILL)
        raise RuntimeError(f"trial {value} fails on its first run")
    card = {"value": value, "square": value * value, "runs": runs, "pid": os.getpid()}
    (folder / "card.json").write_text(json.dumps(card), encoding="utf-8")
    return card


def steps(
    name: str, total: int, counter_dir: str, output_dir: str, hang_at: int | None = None
) -> dict[str, Any]:
    """Resumable work: ``total`` steps, each recorded in ``output_dir/state.json``.

    On its first run with ``hang_at``, it stops after that many steps and sleeps (to be killed).
    A rerun continues from the recorded state; the card says where it started.
    """
    runs = _count(counter_dir, name)
    state_path = Path(output_dir) / "state.json"
    done = json.loads(state_path.read_text())["done"] if state_path.exists() else 0
    started_at = done
    while done < total:
        if hang_at is not None and runs == 1 and done == hang_at:
            (Path(counter_dir) / f"{name}.hanging").touch()
            time.sleep(120)
        done += 1
        state_path.write_text(json.dumps({"done": done}))
    card = {"name": name, "started_at": started_at, "done": done, "runs": runs}
    (Path(output_dir) / "card.json").write_text(json.dumps(card))
    return card


def fake_agent(
    algo: str, forecaster: str, seed: int, output_dir: str, **common: Any
) -> dict[str, Any]:
    """A stand-in for agent training: a card whose score depends on the grid point only.

    Counts its runs in ``<sweep folder>/runs/``.
    """
    runs = _count(str(Path(output_dir).parent / "runs"), f"{algo}-{forecaster}-{seed}")
    score = sum(ord(c) for c in f"{algo}{forecaster}") % 97 + seed
    (Path(output_dir) / "model.txt").write_text(f"{algo} {forecaster} {seed}\n")
    card = {"algo": algo, "forecaster": forecaster, "seed": seed, "score": score, "runs": runs}
    card.update(timesteps=common["total_timesteps"], env_id=common["env_id"])
    (Path(output_dir) / "card.json").write_text(json.dumps(card))
    return card


def no_card(output_dir: str) -> None:
    """Returns without writing its card (a broken trial function)."""
    (Path(output_dir) / "weights.bin").write_bytes(b"\0")
