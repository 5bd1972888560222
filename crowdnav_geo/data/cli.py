"""``crowdgeo data fetch`` and ``crowdgeo data stats``."""

from __future__ import annotations

import argparse
import json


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
    fetch.add_argument("--source", help="base URL or local folder (default: the public source)")
    fetch.add_argument("--dest", help="destination folder (default: the user cache)")
    fetch.add_argument("--timeout", type=float, default=30.0, help="network timeout [s]")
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


def _run_stats(args: argparse.Namespace) -> int:
    from crowdnav_geo.data.stats import split_stats

    if args.json:
        print(json.dumps(split_stats(args.root), indent=2))
    else:
        print_stats_table(args.root)
    return 0
