"""The fetch path against a real HTTP server on 127.0.0.1 serving a copy of the shared data."""

from __future__ import annotations

import functools
import http.server
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from crowdnav_geo.cli import main
from crowdnav_geo.data.fetch import fetch_dataset, file_sha256, shipped_checksums
from crowdnav_geo.errors import ChecksumError, DatasetError

CORRUPT = "train/biwi_hotel_train.txt"
TRUNCATED = "val/students001_val.txt"


class _Handler(http.server.SimpleHTTPRequestHandler):
    """Serves files; ``TRUNCATED`` is cut off mid-body when the server's flag is set."""

    def log_message(self, format: str, *args: object) -> None:
        pass

    def do_GET(self) -> None:
        if getattr(self.server, "truncate", False) and self.path.endswith(TRUNCATED):
            body = (Path(self.directory) / TRUNCATED).read_bytes()
            self.send_response(200)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body[: len(body) // 3])
            self.wfile.flush()
            self.close_connection = True
            return
        super().do_GET()


@pytest.fixture
def served(data_root: Path, tmp_path: Path) -> Iterator[tuple[str, Path, http.server.HTTPServer]]:
    folder = tmp_path / "served"
    for part in ("all_data", "train", "val"):
        shutil.copytree(data_root / part, folder / part)
    handler = functools.partial(_Handler, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", folder, server
    finally:
        server.shutdown()
        server.server_close()


def _leftovers(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.name.endswith(".part")]


def test_shipped_checksums_match_shared(data_root: Path) -> None:
    sums = shipped_checksums()
    assert len(sums) == 24
    for relative, digest in sums.items():
        assert file_sha256(data_root / relative) == digest


def test_good_fetch_then_skip(served: tuple[str, Path, object], tmp_path: Path) -> None:
    url, _, _ = served
    dest = tmp_path / "cache"
    report = fetch_dataset(url, dest)
    assert len(report.downloaded) == 24 and not report.skipped
    for relative, digest in shipped_checksums().items():
        assert file_sha256(dest / relative) == digest
    again = fetch_dataset(url, dest)
    assert len(again.skipped) == 24 and not again.downloaded


def test_corrupted_file_raises_and_leaves_nothing(
    served: tuple[str, Path, object], tmp_path: Path
) -> None:
    url, folder, _ = served
    with open(folder / CORRUPT, "a") as handle:
        handle.write("9999\t1\t0.0\t0.0\n")
    dest = tmp_path / "cache"
    with pytest.raises(ChecksumError, match=r"checksum mismatch for train/biwi_hotel_train\.txt"):
        fetch_dataset(url, dest)
    assert not (dest / CORRUPT).exists()
    assert not _leftovers(dest)
    assert len(list(dest.rglob("*.txt"))) == 23  # every other file arrived intact


def test_existing_bad_file_is_replaced(served: tuple[str, Path, object], tmp_path: Path) -> None:
    url, _, _ = served
    dest = tmp_path / "cache"
    (dest / "all_data").mkdir(parents=True)
    (dest / "all_data" / "biwi_eth.txt").write_text("garbage")
    report = fetch_dataset(url, dest)
    assert "all_data/biwi_eth.txt" in report.downloaded
    assert (
        file_sha256(dest / "all_data/biwi_eth.txt") == shipped_checksums()["all_data/biwi_eth.txt"]
    )


def test_interrupted_download_leaves_no_partial_file(
    served: tuple[str, Path, http.server.HTTPServer], tmp_path: Path
) -> None:
    url, _, server = served
    server.truncate = True  # type: ignore[attr-defined]
    dest = tmp_path / "cache"
    with pytest.raises(DatasetError, match="failed or was interrupted") as info:
        fetch_dataset(url, dest, timeout=10)
    assert TRUNCATED in str(info.value) and not isinstance(info.value, ChecksumError)
    assert not (dest / TRUNCATED).exists()
    assert not _leftovers(dest)
    server.truncate = False  # type: ignore[attr-defined]
    report = fetch_dataset(url, dest)
    assert report.downloaded == [TRUNCATED]


def test_unreachable_source_names_the_url(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"http://127\.0\.0\.1:9/"):
        fetch_dataset("http://127.0.0.1:9", tmp_path / "cache", timeout=2)


def test_cli_fetch_from_folder(
    data_root: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["data", "fetch", "--source", str(data_root), "--dest", str(tmp_path / "c")]) == 0
    assert "24 downloaded" in capsys.readouterr().out


def test_cli_fetch_error_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        ["data", "fetch", "--source", str(tmp_path / "empty"), "--dest", str(tmp_path / "c")]
    )
    assert code == 2
    assert "does not exist in the source folder" in capsys.readouterr().err


def test_offline_fetch_reports_one_line_per_failure_class(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dest = tmp_path / "cache"
    assert main(["data", "fetch", "--source", "http://127.0.0.1:9", "--dest", str(dest)]) == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert lines[0] == "crowdgeo: error: 24 of 24 ETH/UCY files failed:"
    assert len(lines) == 3 and len(err) < 600, err  # not the same error 24 times
    assert lines[1].startswith("  24 x connection (the rest not tried): cannot reach http://")
    assert "crowdgeo data fetch --source DIR" in lines[2]
    assert not list(dest.rglob("*.txt")) and not _leftovers(dest)


def test_mixed_failures_are_grouped_by_class(data_root: Path, tmp_path: Path) -> None:
    source = tmp_path / "source"
    for part in ("all_data", "train"):  # val/ missing: 8 files
        shutil.copytree(data_root / part, source / part)
    with open(source / CORRUPT, "a") as handle:  # and one corrupt file
        handle.write("9999\t1\t0.0\t0.0\n")
    with pytest.raises(DatasetError) as info:
        fetch_dataset(str(source), tmp_path / "cache")
    assert not isinstance(info.value, ChecksumError)
    lines = str(info.value).splitlines()
    assert lines[0] == "9 of 24 ETH/UCY files failed:"
    classes = sorted(line.split(":")[0].strip() for line in lines[1::2])
    assert classes == ["1 x checksum", "8 x missing"]
    assert len(lines) == 5 and all(line.startswith("    -> ") for line in lines[2::2])
