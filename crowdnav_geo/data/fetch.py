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

from crowdnav_geo.data.recordings import default_cache_root
from crowdnav_geo.errors import ChecksumError, DatasetError
from crowdnav_geo.io import atomic_path

#: The public source named in ``shared/spec/PAPER.md``; ``<source>/<part>/<file>`` is one file.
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


def _copy_one(source: str, relative: str, target: Path, expected: str, timeout: float) -> None:
    """Copy or download one file to ``target`` atomically, checking its SHA-256 first."""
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
            except (urllib.error.URLError, http.client.HTTPException, OSError) as error:
                message = f"download of {url} failed or was interrupted: {error!r}"
                raise DatasetError(message) from error
        else:
            origin = Path(source) / relative
            if not origin.is_file():
                raise DatasetError(f"{origin} does not exist in the source folder {source}")
            with open(origin, "rb") as handle:
                for chunk in iter(lambda: handle.read(CHUNK_BYTES), b""):
                    digest.update(chunk)
                    out.write(chunk)
        out.flush()
        if digest.hexdigest() != expected:
            raise ChecksumError(
                f"checksum mismatch for {relative} from {source}: got {digest.hexdigest()}, "
                f"expected {expected}; the file was not saved"
            )


def fetch_dataset(
    source: str | None = None,
    dest: str | os.PathLike[str] | None = None,
    timeout: float = 30.0,
    on_file: Callable[[str, str], None] | None = None,
) -> FetchReport:
    """Download (or copy) the 24 ETH/UCY files into ``dest``, verifying every checksum.

    Files already present with the right checksum are skipped. Each file is written to a temporary
    name and renamed only once its checksum matches, so a corrupt or interrupted download leaves no
    partial file behind. Every file is attempted; failures are raised together at the end.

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
    failures: list[DatasetError] = []
    for relative, expected in sorted(shipped_checksums().items()):
        target = folder / relative
        if target.is_file() and file_sha256(target) == expected:
            report.skipped.append(relative)
            status = "skipped"
        else:
            try:
                _copy_one(source, relative, target, expected, timeout)
            except DatasetError as error:
                failures.append(error)
                continue
            report.downloaded.append(relative)
            status = "downloaded"
        if on_file is not None:
            on_file(relative, status)
    if failures:
        message = "; ".join(str(error) for error in failures)
        kind = (
            ChecksumError if all(isinstance(e, ChecksumError) for e in failures) else DatasetError
        )
        raise kind(f"{len(failures)} of {len(shipped_checksums())} files failed: {message}")
    return report
