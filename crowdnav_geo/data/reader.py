"""Reading ETH/UCY trajectory files: ``frame ped x y`` per line, tabs or spaces, metres.

Every file is validated, and each problem is reported with the file and line: text that is not
UTF-8 (a binary file), a wrong column count, non-numeric or non-finite values, ids that are not
whole numbers (or beyond 2^53), duplicate rows, positions beyond :data:`MAX_ABS_COORDINATE_M`
(a decision: the recordings span tens of metres, and simulations park absent pedestrians at
10 km), and frame ids off the recording's grid (every id is the first one plus a multiple of
``FRAME_ID_STEP`` = 10, i.e. 0.4 s).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdnav_geo.data.recordings import FRAME_ID_PERIOD_S, FRAME_ID_STEP
from crowdnav_geo.errors import DatasetError, DatasetNotFoundError

#: [m] largest accepted |x| or |y| of a recorded position.
MAX_ABS_COORDINATE_M = 1000.0
#: Largest accepted |frame id| and |pedestrian id| (integers exact in a float64).
MAX_ABS_ID = 2**53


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
    if abs(value) > MAX_ABS_ID:
        raise DatasetError(f"{where}: {what} {text!r} is beyond +-2^53")
    return int(value)


def _fast_rows(file: Path) -> np.ndarray | None:
    """Parse with numpy; None if anything looks wrong (the careful reader then names the line)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # an empty file: reported below
            rows = np.loadtxt(file, dtype=np.float64, ndmin=2)
    except ValueError:  # UnicodeDecodeError included
        return None
    if rows.shape[0] == 0 or rows.shape[1] != 4 or not np.isfinite(rows).all():
        return None
    ids = rows[:, :2]
    if (ids != np.round(ids)).any() or (np.abs(ids) > MAX_ABS_ID).any():
        return None
    if (np.abs(rows[:, 2:]) > MAX_ABS_COORDINATE_M).any():
        return None
    frames = ids[:, 0]
    if ((frames - frames.min()) % FRAME_ID_STEP).any():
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
        DatasetError: A file that is not UTF-8 text, an empty file, a wrong column count, a
            non-numeric value, NaN or inf, an id beyond 2^53, a position beyond
            ``MAX_ABS_COORDINATE_M``, a frame id off the grid, or a duplicate (frame,
            pedestrian) pair; the message names the file and line.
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
    lines: list[int] = []
    seen: dict[tuple[int, int], int] = {}
    for number, line in enumerate(_text_lines(file), start=1):
        fields = line.split()
        if not fields:
            continue
        where = f"{file}:{number}"
        if len(fields) != 4:
            raise DatasetError(f"{where}: expected 4 columns (frame ped x y), found {len(fields)}")
        frame = _parse_int_id(fields[0], "frame id", where)
        ped = _parse_int_id(fields[1], "pedestrian id", where)
        try:
            x, y = float(fields[2]), float(fields[3])
        except ValueError:
            raise DatasetError(f"{where}: position {fields[2:]} is not numeric") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise DatasetError(f"{where}: position ({fields[2]}, {fields[3]}) is NaN or inf")
        if max(abs(x), abs(y)) > MAX_ABS_COORDINATE_M:
            raise DatasetError(
                f"{where}: position ({fields[2]}, {fields[3]}) is beyond "
                f"+-{MAX_ABS_COORDINATE_M:g} m (ETH/UCY scenes span tens of metres)"
            )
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
        lines.append(number)
    if not frames:
        raise DatasetError(f"{file}: the file holds no trajectory rows")
    first = min(frames)
    for frame, number in zip(frames, lines, strict=True):
        if (frame - first) % FRAME_ID_STEP:
            raise DatasetError(
                f"{file}:{number}: frame id {frame} is off the recording's grid (ids are "
                f"{first} + k * {FRAME_ID_STEP}, 0.4 s apart)"
            )
    return _sorted(
        np.asarray(frames, dtype=np.int64),
        np.asarray(peds, dtype=np.int64),
        np.asarray(xy, dtype=np.float64),
        file,
    )


def _text_lines(file: Path) -> list[str]:
    """The file's lines, or a DatasetError naming the file and line if it is not UTF-8 text."""
    data = file.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise DatasetError(
            f"{file}:{line}: not a text trajectory file (byte 0x{data[error.start]:02x} at offset "
            f"{error.start} is not UTF-8); expected rows of 'frame ped x y'"
        ) from None
    return text.splitlines()


def _sorted(frames: np.ndarray, peds: np.ndarray, xy: np.ndarray, file: Path) -> Trajectories:
    order = np.lexsort((peds, frames))
    return Trajectories(frames=frames[order], peds=peds[order], xy=xy[order], path=file)
