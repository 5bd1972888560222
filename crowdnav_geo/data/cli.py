"""``crowdgeo data fetch`` and ``crowdgeo data stats``."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Attach the ``data`` command group."""
    data = subparsers.add_parser("data", help="download and inspect the ETH/UCY datasets")
    commands = data.add_subparsers(dest="data_command", metavar="SUBCOMMAND", required=True)

    fetch = commands.add_parser(
        "fetch",
        help="download the 24 ETH/UCY files into the cache, verifying their SHA-256",
        description="Download (or copy from a folder) the ETH/UCY files, verify each against the "
        "checksums shipped in the package, and write them atomically. Valid files already "
        "present are skipped.",
    )
    fetch.add_argument(
        "--source",
        help="base URL, or a local folder holding all_data/, train/ and val/ "
        "(default: the public source)",
    )
    fetch.add_argument("--dest", help="destination folder (default: the user cache)")
    fetch.add_argument("--timeout", type=float, default=30.0, help="network timeout per file [s]")
    fetch.set_defaults(func=_run_fetch)

    stats = commands.add_parser(
        "stats",
        help="windows / pedestrians / max pedestrians of every leave-one-out split",
    )
    stats.add_argument("--root", help="ETH/UCY folder (default: $CROWDGEO_DATA, else the cache)")
    stats.add_argument("--json", action="store_true", help="print JSON instead of a table")
    stats.set_defaults(func=_run_stats)


def _run_fetch(args: argparse.Namespace) -> int:
    from crowdnav_geo.data.fetch import fetch_dataset
    from crowdnav_geo.data.recordings import default_cache_root

    dest = args.dest or str(default_cache_root())
    report = fetch_dataset(
        args.source,
        dest,
        timeout=args.timeout,
        on_file=lambda name, status: print(f"{status:>10}  {name}"),
    )
    print(f"{len(report.downloaded)} downloaded, {len(report.skipped)} already valid, in {dest}")
    return 0


def print_stats_table(root: str | None) -> None:
    """Print the split counts as a markdown table."""
    from crowdnav_geo.data.stats import split_stats, stats_markdown

    print(stats_markdown(split_stats(root)))


def data_root_or_fail(root: str | None) -> Path:
    """The ETH/UCY folder the loader would read (``root``, ``$CROWDGEO_DATA``, the user cache).

    Raises:
        DatasetNotFoundError: Some of the 24 files are missing there; the message says how to get
            them (``crowdgeo data fetch``, or ``CROWDGEO_DATA``).
    """
    from crowdnav_geo.data.fetch import data_not_found_message, missing_files
    from crowdnav_geo.data.recordings import DATA_ENV_VAR, default_data_root
    from crowdnav_geo.errors import DatasetNotFoundError

    folder = default_data_root(root)
    if missing_files(folder):
        origin = (
            "--root"
            if root is not None
            else f"${DATA_ENV_VAR}"
            if os.environ.get(DATA_ENV_VAR)
            else "the user cache"
        )
        raise DatasetNotFoundError(data_not_found_message([(origin, folder)]))
    return folder


def _run_stats(args: argparse.Namespace) -> int:
    from crowdnav_geo.data.stats import split_stats

    root = str(data_root_or_fail(args.root))
    if args.json:
        print(json.dumps(split_stats(root), indent=2))
    else:
        print_stats_table(root)
    return 0
