"""Argument handling shared by the ``crowdgeo`` command and the example and benchmark scripts.

Every script that writes files writes them into one output folder, ``--out DIR``: by default
``crowdgeo-output/`` under the current directory (ignored by git), so running a script never
changes a file of the checkout. ``--out docs/results`` refreshes the committed results. The folder
is created (and checked writable) before any work starts, and files are written atomically.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import sys
import tempfile
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from crowdnav_geo.errors import ConfigError, CrowdGeoError

#: Default output folder of every script, relative to the current directory (git-ignored).
DEFAULT_OUT = Path("crowdgeo-output")
#: The folder of committed results, for ``--out docs/results`` refreshes.
RESULTS_DIR = Path("docs") / "results"


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows every option's default and keeps the description's line breaks.

    A help text that already states its default (it contains "default"), and on/off flags, are
    shown as written.
    """

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        """Re-wrap paragraphs and list items to the terminal; keep 4-space indented lines as is."""
        out: list[str] = []
        chunk: list[str] = []
        leads = ("", "")

        def flush() -> None:
            if chunk:
                first, rest = indent + leads[0], indent + leads[1]
                filled = " ".join(chunk)
                out.extend(
                    textwrap.wrap(filled, width, initial_indent=first, subsequent_indent=rest)
                )
                chunk.clear()

        for line in text.splitlines():
            item = re.match(r"(\s*)(?:[-*]|\d+\.)\s+", line)
            if not line.strip():
                flush()
                out.append("")
            elif line.startswith("    ") and not chunk:
                out.append(indent + line)  # a command or code line
            elif item:
                flush()
                leads = (item.group(1), " " * len(item.group(0)))
                chunk.append(line.strip())
            else:
                if not chunk:
                    leads = ("", "")
                chunk.append(line.strip())
        flush()
        return "\n".join(out)

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or action.nargs == 0:
            return text
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` using :class:`HelpFormatter`, also in sub-commands."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)


def plain_text(doc: str | None) -> str:
    """``doc`` without reST markup (double back-quotes, ``:role:`name``` references), for --help."""
    text = re.sub(r":[a-z]+:`~?([^`]*)`", r"\1", (doc or "").strip())
    return text.replace("``", "")


def script_parser(doc: str | None, *, out: bool = False, **kwargs: Any) -> Parser:
    """The parser of an example or benchmark script, described by its module docstring.

    Args:
        doc: The script's ``__doc__``; it becomes the ``--help`` description.
        out: Add ``--out DIR`` (default :data:`DEFAULT_OUT`).
        **kwargs: Passed to :class:`argparse.ArgumentParser`.
    """
    parser = Parser(description=plain_text(doc), **kwargs)
    if out:
        parser.add_argument(
            "--out",
            type=Path,
            default=DEFAULT_OUT,
            help="output folder, created if missing; --out docs/results refreshes the committed "
            "results",
        )
    return parser


def output_folder(path: str | os.PathLike[str]) -> Path:
    """Create ``path`` (a folder) if missing and check it is writable, before any work starts.

    Raises:
        ConfigError: ``path`` is a file, or the folder cannot be created or written.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"--out {folder}: is a file; --out names a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise ConfigError(f"--out {folder}: cannot write there ({error.strerror})") from error
    return folder


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A markdown table of ``rows`` (cells already formatted) under ``header``."""
    lines = [header, ["---"] * len(header), *rows]
    return "\n".join("| " + " | ".join(line) + " |" for line in lines)


def command_line(script: str, argv: Sequence[str] | None = None) -> str:
    """The shell command that ran ``script`` with ``argv`` (default ``sys.argv[1:]``), quoted."""
    return shlex.join(["python", script, *(sys.argv[1:] if argv is None else argv)])


def run_script(main: Callable[[], int | None]) -> NoReturn:
    """Run a script's ``main`` and exit; a library error is one ``<script>: error:`` line (exit 2).

    A :class:`~crowdnav_geo.errors.CrowdGeoError` (missing data, bad config, ...) is bad input, not
    a bug: it is printed without a traceback.
    """
    try:
        code = main()
    except CrowdGeoError as error:
        print(f"{Path(sys.argv[0]).name}: error: {error}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)
    sys.exit(int(code or 0))


def import_pysocialforce() -> Any:
    """Import PySocialForce without the ``file.log`` its logger opens in the current directory.

    PySocialForce's logging module opens ``file.log`` at import; the import runs in a scratch
    folder and that file handler is closed and removed.

    Returns:
        The ``pysocialforce`` module.
    """
    import logging

    if "pysocialforce" in sys.modules:
        return sys.modules["pysocialforce"]
    previous = os.getcwd()
    with tempfile.TemporaryDirectory() as scratch:
        os.chdir(scratch)
        try:
            import pysocialforce
        except ImportError as error:
            raise SystemExit(
                f"PySocialForce is missing ({error}): pip install 'crowdnav-geo[bench]'"
            ) from error
        finally:
            os.chdir(previous)
            for name in list(logging.root.manager.loggerDict):
                logger = logging.getLogger(name)
                for handler in list(logger.handlers):
                    if isinstance(handler, logging.FileHandler):
                        logger.removeHandler(handler)
                        handler.close()
    return pysocialforce
