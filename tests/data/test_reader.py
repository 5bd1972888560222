from pathlib import Path

import numpy as np
import pytest

from crowdnav_geo.data import read_trajectories
from crowdnav_geo.errors import DatasetError, DatasetNotFoundError


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "rec.txt"
    path.write_text(text)
    return path


def test_reads_tabs_and_spaces_sorted(tmp_path: Path) -> None:
    path = _write(tmp_path, "20\t2\t1.0\t2.0\n10 1  0.5 -0.5\n10\t2.0\t3\t4\n\n")
    traj = read_trajectories(path)
    np.testing.assert_array_equal(traj.frames, [10, 10, 20])
    np.testing.assert_array_equal(traj.peds, [1, 2, 2])
    np.testing.assert_allclose(traj.xy, [[0.5, -0.5], [3, 4], [1, 2]])
    np.testing.assert_allclose(traj.times, [0.4, 0.4, 0.8])


def test_reads_every_shipped_recording(data_root: Path) -> None:
    files = sorted((data_root / "all_data").glob("*.txt"))
    assert len(files) == 8
    for file in files:
        traj = read_trajectories(file)
        assert len(traj) > 1000
        assert np.isfinite(traj.xy).all()


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("10\t1\t1.0\t2.0\n20\t1\t1.0\n", 2, "expected 4 columns"),
        ("10\t1\t1.0\t2.0\t5\n", 1, "found 5"),
        ("10\t1\tabc\t2.0\n", 1, "not numeric"),
        ("ten\t1\t1.0\t2.0\n", 1, "frame id 'ten' is not a number"),
        ("10\t1\t1.0\t2.0\n20\t1\tnan\t2.0\n", 2, "NaN or inf"),
        ("10\t1\t1.0\tinf\n", 1, "NaN or inf"),
        ("10.5\t1\t1.0\t2.0\n", 1, "not a whole number"),
        ("10\t1\t1.0\t2.0\n10\t1.0\t3.0\t2.0\n", 2, "duplicate row for frame 10, pedestrian 1"),
    ],
)
def test_bad_rows_name_file_and_line(tmp_path: Path, text: str, line: int, words: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(DatasetError, match=words) as info:
        read_trajectories(path)
    assert f"{path}:{line}" in str(info.value)


def test_empty_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "\n  \n")
    with pytest.raises(DatasetError, match="no trajectory rows") as info:
        read_trajectories(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DatasetNotFoundError, match="does not exist"):
        read_trajectories(tmp_path / "nope.txt")


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("10\t1\t1e300\t2.0\n", 1, "beyond"),
        ("10\t1\t1.0\t2.0\n20\t1\t1.0\t-1500\n", 2, "beyond"),
        ("1e300\t1\t1.0\t2.0\n", 1, "2\\^53"),
        ("10\t1\t1.0\t2.0\n20\t1\t1.0\t2.0\n25\t1\t1.0\t2.0\n", 3, "off the recording's grid"),
        ("10\t1\t1.0\t2.0\n13\t2\t1.0\t2.0\n", 2, "off the recording's grid"),
    ],
)
def test_absurd_values_and_off_grid_frames_name_file_and_line(
    tmp_path: Path, text: str, line: int, words: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(DatasetError, match=words) as info:
        read_trajectories(path)
    assert f"{path}:{line}" in str(info.value)


@pytest.mark.parametrize(
    "data", [bytes(range(256)) * 4, b"10\t1\t1.0\t2.0\n\xff\xfe\x00garbage\n", b"\x89PNG\r\n\x1a\n"]
)
def test_binary_garbage_is_a_clear_error_naming_the_file(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "garbage.txt"
    path.write_bytes(data)
    with pytest.raises(DatasetError, match=r"garbage\.txt") as info:
        read_trajectories(path)
    assert "UnicodeDecodeError" not in repr(info.value)
