"""Package-level promises: a light import, the README's two commands and CI running them."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _modules_after(statement: str) -> set[str]:
    code = f"import sys; {statement}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return set(out.stdout.split())


def test_import_crowdnav_geo_is_light() -> None:
    loaded = _modules_after("import crowdnav_geo")
    for heavy in ("torch", "pygame", "pymunk", "stable_baselines3", "matplotlib"):
        assert heavy not in loaded, f"`import crowdnav_geo` imported {heavy}"


def test_data_layer_imports_no_torch() -> None:
    loaded = _modules_after("import crowdnav_geo.data")
    assert "torch" not in loaded and "pygame" not in loaded


def _readme_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    return [block.strip() for block in blocks[:2]]


def test_readme_opens_with_two_commands_that_ci_runs() -> None:
    install, test = _readme_commands()
    assert 'pip install -e ".[all]" torch==2.13.0' in install and "crowdgeo demo" in install
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert install in ci, ".ci/run must run README command 1 verbatim"
    assert any(line.strip().startswith(test) for line in ci), ".ci/run must run README command 2"


def test_cli_version_and_help() -> None:
    from crowdnav_geo import __version__
    from crowdnav_geo.cli import build_parser

    parser = build_parser()
    assert "data" in parser.format_help()
    out = subprocess.run(
        [sys.executable, "-m", "crowdnav_geo.cli", "--version"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert __version__ in out
