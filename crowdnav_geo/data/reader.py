"""Reading ETH/UCY trajectory files: ``frame ped x y`` per line, tabs or spaces, metres."""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdnav_geo.data.recordings import FRAME_ID_PERIOD_S
from crowdnav_geo.errors import DatasetError, DatasetNotFoundError


@dataclass(frozen=True)
class Trajectories:
    """All rows of one recording, sorted by (frame, pedestrian).

    Attributes:
        frames: int64 [R] frame ids (time = id * 0.04 s).
        peds: int64 [R] pedestrian ids.
        xy: float64 [R, 2] positions [m].
        path: The file the rows came from.
    """

    frames: np.ndarray
    peds: np.ndarray
    xy: np.ndarray
    path: Path

    @property
    def times(self) -> np.ndarray:
        """float64 [R] time of each row [s]."""
        return self.frames * FRAME_ID_PERIOD_S

    def __len__(self) -> int:
        return int(self.frames.shape[0])


def _parse_int_id(text: str, what: str, where: str) -> int:
    try:
        value = float(text)
    except ValueError:
        raise DatasetError(f"{where}: {what} {text!r} is not a number") from None
    if not math.isfinite(value) or value != int(value):
        raise DatasetError(f"{where}: {what} {text!r} is not a whole number")
    return int(value)


def _fast_rows(file: Path) -> np.ndarray | None:
    """Parse with numpy; None if anything looks wrong (the careful reader then names the line)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # an empty file: reported below
            rows = np.loadtxt(file, dtype=np.float64, ndmin=2)
    except ValueError:
        return None
    if rows.shape[0] == 0 or rows.shape[1] != 4 or not np.isfinite(rows).all():
        return None
    ids = rows[:, :2]
    if (ids != np.round(ids)).any():
        return None
    pairs = ids.astype(np.int64)
    if len(np.unique(pairs, axis=0)) != len(pairs):
        return None
    return rows


def read_trajectories(path: str | os.PathLike[str]) -> Trajectories:
    """Read and validate one ETH/UCY file.

    Args:
        path: A text file with four whitespace-separated columns: frame id, pedestrian id, x, y.

    Returns:
        The rows, sorted by frame then pedestrian.

    Raises:
        DatasetNotFoundError: The file does not exist.
        DatasetError: An empty file, a wrong column count, a non-numeric value, NaN or inf, or a
            duplicate (frame, pedestrian) pair; the message names the file and line.
    """
    file = Path(path)
    if not file.is_file():
        raise DatasetNotFoundError(f"trajectory file {file} does not exist")
    rows = _fast_rows(file)
    if rows is not None:
        return _sorted(rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64), rows[:, 2:], file)
    frames: list[int] = []
    peds: list[int] = []
    xy: list[tuple[float, float]] = []
    seen: dict[tuple[int, int], int] = {}
    with open(file, encoding="utf-8") as handle:
        for number, line in enumerate(handle, start=1):
            fields = line.split()
            if not fields:
                continue
            where = f"{file}:{number}"
            if len(fields) != 4:
                raise DatasetError(
                    f"{where}: expected 4 columns (frame ped x y), found {len(fields)}"
                )
            frame = _parse_int_id(fields[0], "frame id", where)
            ped = _parse_int_id(fields[1], "pedestrian id", where)
            try:
                x, y = float(fields[2]), float(fields[3])
            except ValueError:
                raise DatasetError(f"{where}: position {fields[2:]} is not numeric") from None
            if not (math.isfinite(x) and math.isfinite(y)):
                raise DatasetError(f"{where}: position ({fields[2]}, {fields[3]}) is NaN or inf")
            key = (frame, ped)
            if key in seen:
                raise DatasetError(
                    f"{where}: duplicate row for frame {frame}, pedestrian {ped} "
                    f"(first seen on line {seen[key]})"
                )
            seen[key] = number
            frames.append(frame)
            peds.append(ped)
            xy.append((x, y))
    if not frames:
        raise DatasetError(f"{file}: the file holds no trajectory rows")
    return _sorted(
        np.asarray(frames, dtype=np.int64),
        np.asarray(peds, dtype=np.int64),
        np.asarray(xy, dtype=np.float64),
        file,
    )


def _sorted(frames: np.ndarray, peds: np.ndarray, xy: np.ndarray, file: Path) -> Trajectories:
    order = np.lexsort((peds, frames))
    return Trajectories(frames=frames[order], peds=peds[order], xy=xy[order], path=file)
