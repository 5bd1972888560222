"""``crowdgeo demo``: the README's main job (replaced by the predictor-in-the-loop demo)."""

from __future__ import annotations

import argparse


def add_parser(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Attach ``crowdgeo demo``."""
    parser = subparsers.add_parser("demo", help="run the main demo on the embedded default")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the ETH/UCY dataset statistics (the interim demo until the environment lands)."""
    from crowdnav_geo.data.cli import print_stats_table

    print_stats_table(root=None)
    return 0
