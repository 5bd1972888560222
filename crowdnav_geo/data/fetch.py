"""Downloading the ETH/UCY files into the cache, verified against checksums shipped inside."""

from __future__ import annotations

import hashlib
import http.client
import os
import urllib.error
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from crowdnav_geo.data.recordings import DATA_ENV_VAR, default_cache_root
from crowdnav_geo.errors import ChecksumError, DatasetError
from crowdnav_geo.io import atomic_path

#: The public source of the files (Social-STGCNN's repository); ``<source>/<part>/<file>`` is one.
DEFAULT_SOURCE = (
    "https://raw.githubusercontent.com/abduallahmohamed/Social-STGCNN/master/datasets/raw"
)
CHUNK_BYTES = 1 << 16


@dataclass
class FetchReport:
    """What :func:`fetch_dataset` did, by relative path (``train/biwi_eth_train.txt``)."""

    downloaded: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)


def shipped_checksums() -> dict[str, str]:
    """Relative path -> SHA-256 hex digest of the 24 ETH/UCY files, as shipped in the package."""
    text = resources.files("crowdnav_geo").joinpath("resources/eth_ucy.sha256").read_text()
    sums = {}
    for line in text.splitlines():
        if line.strip():
            digest, name = line.split(maxsplit=1)
            sums[name.strip()] = digest
    return sums


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 hex digest of a file, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(CHUNK_BYTES), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _is_url(source: str) -> bool:
    return "://" in source


@dataclass(frozen=True)
class _Failure:
    """One file that could not be fetched: its failure class and what happened."""

    kind: str  # "connection", "http <code>", "interrupted", "missing", "checksum"
    relative: str
    detail: str


class _FailedFile(Exception):
    def __init__(self, failure: _Failure) -> None:
        super().__init__(failure.detail)
        self.failure = failure


def _copy_one(source: str, relative: str, target: Path, expected: str, timeout: float) -> None:
    """Copy or download one file to ``target`` atomically, checking its SHA-256 first.

    Raises:
        _FailedFile: The file could not be fetched or did not match its checksum.
    """
    digest = hashlib.sha256()
    with atomic_path(target) as tmp, open(tmp, "wb") as out:
        if _is_url(source):
            url = f"{source.rstrip('/')}/{relative}"
            try:
                with urllib.request.urlopen(url, timeout=timeout) as response:
                    announced = response.headers.get("Content-Length")
                    received = 0
                    for chunk in iter(lambda: response.read(CHUNK_BYTES), b""):
                        digest.update(chunk)
                        out.write(chunk)
                        received += len(chunk)
                if announced is not None and received != int(announced):
                    raise http.client.IncompleteRead(b"", int(announced) - received)
            except urllib.error.HTTPError as error:
                detail = f"HTTP {error.code} {error.reason} for {url}"
                raise _FailedFile(_Failure(f"http {error.code}", relative, detail)) from error
            except urllib.error.URLError as error:  # no connection: DNS, refused, offline
                detail = f"cannot reach {url}: {error.reason}"
                raise _FailedFile(_Failure("connection", relative, detail)) from error
            except (http.client.HTTPException, OSError) as error:
                detail = f"download of {url} failed or was interrupted: {error!r}"
                raise _FailedFile(_Failure("interrupted", relative, detail)) from error
        else:
            origin = Path(source) / relative
            if not origin.is_file():
                detail = f"{origin} does not exist in the source folder {source}"
                raise _FailedFile(_Failure("missing", relative, detail))
            with open(origin, "rb") as handle:
                for chunk in iter(lambda: handle.read(CHUNK_BYTES), b""):
                    digest.update(chunk)
                    out.write(chunk)
        out.flush()
        if digest.hexdigest() != expected:
            detail = (
                f"checksum mismatch for {relative} from {source}: got {digest.hexdigest()}, "
                f"expected {expected}; the file was not saved"
            )
            raise _FailedFile(_Failure("checksum", relative, detail))


#: Failure class -> what to try next, shown once under the class's line.
_ADVICE = {
    "connection": "offline or behind a firewall? Copy the files from a folder with the same "
    "layout (all_data/, train/, val/): crowdgeo data fetch --source DIR",
    "interrupted": "run the same command again: files already verified are skipped",
    "missing": "--source DIR must hold all_data/, train/ and val/ with the 24 ETH/UCY files",
    "checksum": "the source's files differ from the ETH/UCY release the package was made for; "
    "use another copy (crowdgeo data fetch --source DIR)",
}


def _failure_report(failures: list[_Failure], not_attempted: list[str], total: int) -> str:
    """One line per failure class (with its count, first file and advice), not one per file."""
    lines = [f"{len(failures) + len(not_attempted)} of {total} ETH/UCY files failed:"]
    kinds: dict[str, list[_Failure]] = {}
    for failure in failures:
        kinds.setdefault(failure.kind, []).append(failure)
    for kind, group in kinds.items():
        count = len(group) + (len(not_attempted) if kind == "connection" else 0)
        names = ", ".join(f.relative for f in group[:3]) + (", ..." if len(group) > 3 else "")
        skipped = " (the rest not tried)" if kind == "connection" and not_attempted else ""
        lines.append(f"  {count} x {kind}{skipped}: {group[0].detail} [{names}]")
        advice = _ADVICE.get(kind, "the server refused the file; try another --source")
        lines.append(f"    -> {advice}")
    return "\n".join(lines)


def fetch_dataset(
    source: str | None = None,
    dest: str | os.PathLike[str] | None = None,
    timeout: float = 30.0,
    on_file: Callable[[str, str], None] | None = None,
) -> FetchReport:
    """Download (or copy) the 24 ETH/UCY files into ``dest``, verifying every checksum.

    Files already present with the right checksum are skipped. Each file is written to a temporary
    name and renamed only once its checksum matches, so a corrupt or interrupted download leaves no
    partial file behind. Every file is attempted, except after a failure to connect at all (no
    network, unknown host, refused): the remaining downloads would fail the same way. Failures are
    raised together at the end, one line per failure class with what to try next.

    Args:
        source: A base URL (``<source>/<part>/<file>``) or a local folder with the same layout.
            Default: :data:`DEFAULT_SOURCE`.
        dest: Destination folder. Default: the user cache (:func:`default_cache_root`).
        timeout: Per-request network timeout [s].
        on_file: Called as ``on_file(relative_path, "downloaded" | "skipped")`` after each file.

    Returns:
        Which files were downloaded and which skipped.

    Raises:
        ChecksumError: At least one file did not match its checksum (and no other error occurred).
        DatasetError: A file could not be fetched.
    """
    source = source or DEFAULT_SOURCE
    folder = Path(dest) if dest is not None else default_cache_root()
    report = FetchReport()
    failures: list[_Failure] = []
    not_attempted: list[str] = []
    checksums = sorted(shipped_checksums().items())
    for relative, expected in checksums:
        target = folder / relative
        if target.is_file() and file_sha256(target) == expected:
            report.skipped.append(relative)
            status = "skipped"
        elif any(f.kind == "connection" for f in failures):
            not_attempted.append(relative)
            continue
        else:
            try:
                _copy_one(source, relative, target, expected, timeout)
            except _FailedFile as error:
                failures.append(error.failure)
                continue
            report.downloaded.append(relative)
            status = "downloaded"
        if on_file is not None:
            on_file(relative, status)
    if failures:
        message = _failure_report(failures, not_attempted, len(checksums))
        only_checksums = all(f.kind == "checksum" for f in failures)
        raise (ChecksumError if only_checksums else DatasetError)(message)
    return report


def missing_files(root: str | os.PathLike[str]) -> list[str]:
    """The ETH/UCY files (relative paths, ``train/biwi_eth_train.txt``) absent under ``root``."""
    folder = Path(root)
    return [
        relative for relative in sorted(shipped_checksums()) if not (folder / relative).is_file()
    ]


def data_not_found_message(looked_in: list[tuple[str, Path]]) -> str:
    """What to do when no folder holds the ETH/UCY files.

    Args:
        looked_in: ``(where it came from, folder)`` of every place searched, in order.
    """
    places = "; ".join(
        f"{origin}: {folder} ({len(missing_files(folder))} of 24 files missing)"
        for origin, folder in looked_in
    )
    return (
        f"ETH/UCY data not found (looked in {places}). Download it with `crowdgeo data fetch` "
        f"(into {default_cache_root()}; offline: `crowdgeo data fetch --source DIR`), or set "
        f"{DATA_ENV_VAR}=/path/to/eth_ucy, a folder holding all_data/, train/ and val/."
    )
