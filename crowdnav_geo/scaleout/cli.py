"""Command-line options shared by every command that runs a sweep of trials."""

from __future__ import annotations

import argparse
from typing import Any

from crowdnav_geo.scaleout.runner import BACKENDS


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--backend local|ray``, ``--address ADDR`` and ``--jobs N`` to ``parser``."""
    group = parser.add_argument_group("scale-out")
    group.add_argument(
        "--backend",
        default="local",
        choices=BACKENDS,
        help="local: processes on this machine; ray: Ray tasks (the ray extra)",
    )
    group.add_argument(
        "--address",
        default=None,
        help="ray: a running cluster ('auto', 'HOST:6379', 'ray://HOST:10001'); "
        "default: start a local Ray instance",
    )
    group.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="trials at once (default: every core; with --address, every free CPU of the cluster)",
    )


def backend_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``backend``, ``address`` and ``jobs`` from parsed arguments, for ``run_trials``."""
    return {"backend": args.backend, "address": args.address, "jobs": args.jobs}
