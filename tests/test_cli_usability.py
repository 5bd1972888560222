"""`crowdgeo` as a user meets it: every --help documents every option, bad input is one line."""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from crowdnav_geo.cli import build_parser, main

#: Words that point at files a user of the package does not have.
FORBIDDEN = ("issue", "PAPER.md", "STYLE.md", "shared/spec", "the brief")


def _parsers(
    parser: argparse.ArgumentParser, name: str = "crowdgeo"
) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


PARSERS = dict(_parsers(build_parser()))


def test_every_subcommand_is_walked() -> None:
    for name in ("crowdgeo demo", "crowdgeo env eval", "crowdgeo data fetch", "crowdgeo forecast"):
        assert name in PARSERS


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_help_documents_every_option(name: str) -> None:
    parser = PARSERS[name]
    text = parser.format_help()
    for word in FORBIDDEN:
        assert word.lower() not in text.lower(), f"`{name} --help` mentions {word!r}"
    assert "``" not in text and ":class:" not in text, f"`{name} --help` shows reST markup"
    body = text.split("\n\n", 1)[1]  # after the usage lines
    assert max(map(len, body.splitlines())) <= 100, f"`{name} --help`: unwrapped description"
    formatter = parser._get_formatter()
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction | argparse._VersionAction):
            continue
        if isinstance(action, argparse._SubParsersAction):
            assert all(a.help for a in action._choices_actions), f"{name}: undocumented command"
            continue
        label = "/".join(action.option_strings) or action.dest
        assert action.help and action.help.strip(), f"`{name}` {label} has no help text"
        shown = formatter._get_help_string(action) or ""
        if action.nargs != 0 and not action.required:
            assert "default" in shown, f"`{name}` {label}: --help does not state the default"


BAD_INPUT = [
    (["demo", "--planner", "ppo", "--episodes", "1", "--no-gif"], "unknown planner 'ppo'"),
    (["env", "eval", "--planner", "foo", "--episodes", "1"], "unknown planner 'foo'"),
    (["forecast", "table", "--rows", "foo"], "unknown table row 'foo'"),
    (["env", "eval", "--forecasters", "nope", "--episodes", "1"], "unknown forecaster 'nope'"),
    (["env", "eval", "--env", "Nope-v0"], "not a registered id"),
    (["env", "eval", "--config", "no/such/file.toml"], "scenario file not found"),
    (["demo", "--episodes", "0"], "--episodes must be >= 1"),
    (["forecast", "train", "--config", "{bad", "--out", "unused"], "--config: not valid JSON"),
    (["forecast", "train", "--cv-fraction", "0.5", "--out", "unused"], "needs residual_cv"),
    (
        ["forecast", "train", "--residual-cv", "--cv-fraction", "2", "--out", "unused"],
        "cv_fraction must lie in (0, 1]",
    ),
    (["forecast", "evaluate", "--forecaster", "nope"], "unknown forecaster 'nope'"),
]


@pytest.mark.parametrize(
    "argv, words", BAD_INPUT, ids=lambda v: " ".join(v) if isinstance(v, list) else ""
)
def test_bad_input_is_one_clean_error(
    argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("crowdgeo: error: ") and words in captured.err


def test_bad_input_prints_no_traceback() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "crowdnav_geo.cli", "demo", "--planner", "ppo", "--no-gif"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.startswith("crowdgeo: error: unknown planner 'ppo'")


def test_unwritable_gif_fails_before_the_episodes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["demo", "--gif", str(blocker / "demo.gif")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("crowdgeo: error: ") and str(blocker) in err
