"""Every example and benchmark script: a real --help that runs nothing and writes nothing."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.scripting import DEFAULT_OUT, output_folder, plain_text

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = sorted([*REPO.glob("examples/*.py"), *REPO.glob("benchmarks/*.py")], key=lambda p: str(p))
SCRIPTS = [p for p in SCRIPTS if not p.name.startswith("_")]
FORBIDDEN = ("issue", "PAPER.md", "STYLE.md", "shared/spec")


def _option_entries(text: str) -> list[tuple[str, str]]:
    """(option spec, help text) of each entry of the help's options section."""
    section = text.split("\noptions:\n", 1)[1]
    entries: list[tuple[str, str]] = []
    for line in section.splitlines():
        if re.match(r"^  -", line):
            spec, _, rest = line.strip().partition("  ")
            entries.append((spec, rest.strip()))
        elif line.startswith("    ") and entries:
            spec, rest = entries[-1]
            entries[-1] = (spec, f"{rest} {line.strip()}".strip())
    return entries


@pytest.fixture(scope="module")
def helps(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, str, str, list[str]]]:
    """Every script's --help, run at once, from a copy of the scripts in an otherwise empty tree.

    A script writing beside itself (``Path(__file__).parents[1] / "docs"``) or into the current
    folder leaves files in the copy's tree or in its empty working folder: both are listed.
    """
    tree = tmp_path_factory.mktemp("checkout")
    runs = {}
    for script in SCRIPTS:
        copy = tree / script.parent.name / script.name
        copy.parent.mkdir(exist_ok=True)
        copy.write_bytes(script.read_bytes())
    for helper in REPO.glob("benchmarks/_*.py"):
        (tree / "benchmarks" / helper.name).write_bytes(helper.read_bytes())
    copied = {p.relative_to(tree) for p in tree.rglob("*")}
    for script in SCRIPTS:
        cwd = tmp_path_factory.mktemp(script.stem)
        process = subprocess.Popen(
            [sys.executable, str(tree / script.parent.name / script.name), "--help"],
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "MPLBACKEND": "Agg", "PYTHONDONTWRITEBYTECODE": "1"},
        )
        runs[script.name] = (process, cwd)
    results = {}
    for name, (process, cwd) in runs.items():
        out, err = process.communicate(timeout=300)
        results[name] = (process.returncode, out, err, sorted(os.listdir(cwd)))
    written = sorted(str(p.relative_to(tree)) for p in tree.rglob("*"))
    written = [p for p in written if Path(p) not in copied and "__pycache__" not in p]
    assert not written, f"--help wrote into the checkout: {written}"
    return results


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_help_runs_nothing_and_documents_every_option(
    script: Path, helps: dict[str, tuple[int, str, str, list[str]]]
) -> None:
    code, out, err, created = helps[script.name]
    assert code == 0, err
    assert out.startswith("usage: ") and not created, (out, created)
    for word in FORBIDDEN:
        assert word.lower() not in out.lower(), f"{script.name} --help mentions {word!r}"
    assert "``" not in out, f"{script.name} --help shows reST markup"
    for spec, text in _option_entries(out):
        if spec.startswith("-h"):
            continue
        assert text, f"{script.name}: {spec} has no help text"
        if re.match(r"^--[\w-]+ [A-Z_]+", spec):  # takes a value: the default must be shown
            assert "default" in text, f"{script.name}: {spec} does not state its default"
    if "--out" in out:
        assert f"(default: {DEFAULT_OUT})" in " ".join(out.split()).replace("- ", "-")


def test_output_folder_is_created_and_a_file_is_refused(tmp_path: Path) -> None:
    assert output_folder(tmp_path / "a" / "b").is_dir()
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match="is a file; --out names a folder"):
        output_folder(tmp_path / "file")


def test_plain_text_drops_rest_markup() -> None:
    assert plain_text("Run ``crowdgeo demo``; see :func:`make`.") == "Run crowdgeo demo; see make."


def test_pysocialforce_leaves_no_log_file(tmp_path: Path) -> None:
    code = "from crowdnav_geo.scripting import import_pysocialforce as f; f(); f()"
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    assert not list(tmp_path.iterdir())  # no file.log


def test_a_missing_data_error_is_one_line(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "CROWDGEO_DATA"}
    env.update(CROWDGEO_DATA=str(tmp_path / "nowhere"), MPLBACKEND="Agg")
    script = REPO / "examples" / "sim_crowd.py"
    run = subprocess.run(
        [sys.executable, str(script), "--scenario", "replay_zara1", "--steps", "1"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.startswith("sim_crowd.py: error: ETH/UCY file ")
    assert len(run.stderr.strip().splitlines()) == 1


def test_sim_crowd_plot_has_axes_in_metres_and_a_legend() -> None:
    spec = importlib.util.spec_from_file_location("_sim_crowd", REPO / "examples" / "sim_crowd.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    args = module.build_parser().parse_args(["--scenario", "corridor", "--steps", "3"])
    sim, tracks = module.simulate(args)
    assert tracks["humans"].shape[:2] == tracks["present"].shape == (3, args.humans)
    axis = module.plot_trajectories(sim, tracks, "corridor").axes[0]
    assert (axis.get_xlabel(), axis.get_ylabel()) == ("x [m]", "y [m]")
    labels = [text.get_text() for text in axis.get_legend().get_texts()]
    assert labels[:2] == ["robot", "goal"] and "walls" in labels
