"""The ``crowdgeo`` command.

Each command group lives beside the code it drives (``crowdnav_geo/<part>/cli.py``) and exposes
``add_parser(subparsers)``; handlers import their heavy dependencies only when they run.
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys
from collections.abc import Sequence

from crowdnav_geo._version import __version__
from crowdnav_geo.errors import CrowdGeoError
from crowdnav_geo.scripting import Parser

#: Modules that contribute sub-commands, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "crowdnav_geo.demo_cli",
    "crowdnav_geo.envs.cli",
    "crowdnav_geo.data.cli",
    "crowdnav_geo.forecast.cli",
    "crowdnav_geo.policies.cli",
)


def build_parser() -> argparse.ArgumentParser:
    """Return the ``crowdgeo`` argument parser with every command group attached.

    Every (sub-)parser is a :class:`~crowdnav_geo.scripting.Parser`: ``--help`` shows each
    option's default.
    """
    parser = Parser(
        prog="crowdgeo",
        description="Crowd navigation: simulate crowds, forecast pedestrians, train robots.",
    )
    parser.add_argument("--version", action="version", version=f"crowdgeo {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``crowdgeo`` with ``argv`` (default: ``sys.argv[1:]``) and return the exit code.

    Bad input (a :class:`~crowdnav_geo.errors.CrowdGeoError`: unknown name, bad config, missing
    data) ends in one ``crowdgeo: error: ...`` message and exit code 2, as argparse's own errors do;
    a file that cannot be read or written (:class:`OSError`) in one such message and exit code 1.
    """
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(words)
    # the command as typed, for cards and result files (whether from a shell or from main(argv))
    args.command_line = shlex.join(["crowdgeo", *words])
    try:
        code = args.func(args)
    except CrowdGeoError as error:
        print(f"crowdgeo: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"crowdgeo: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("crowdgeo: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
