"""Agent cards, shipped and replicates: a command that pastes into a shell, quoted evaluations."""

from __future__ import annotations

import importlib.util
import json
import shlex
from pathlib import Path

import pytest

from crowdnav_geo.envs.metrics import wilson_interval

REPO = Path(__file__).resolve().parents[1]
#: The shipped agents, and the replicates (other training seeds of a shipped recipe).
CARDS = sorted(REPO.glob("agents/*/card.json")) + sorted(REPO.glob("agents/replicates/*/card.json"))


def _train_ppo_parser():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("_train_ppo", REPO / "examples" / "train_ppo.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build_parser()


def test_there_are_cards() -> None:
    assert CARDS


@pytest.mark.parametrize("path", CARDS, ids=lambda p: p.parent.name)
def test_card_command_pastes_into_a_shell(path: Path) -> None:
    card = json.loads(path.read_text())
    argv = shlex.split(card["command"])
    assert shlex.join(argv) == card["command"]  # quoted exactly as a shell reads it
    if argv[:3] == ["crowdgeo", "policy", "train"]:
        _check_policy_train_command(argv, card, path)
        return
    assert argv[:2] == ["python", "examples/train_ppo.py"]
    args = _train_ppo_parser().parse_args(argv[2:])
    assert args.name == path.parent.name
    assert (args.steps, args.seed, args.n_envs) == (
        card["total_timesteps"],
        card["seed"],
        card["n_envs"],
    )
    assert args.extractor == card["extractor"] and args.humans == card["config"]["num_humans"]
    assert json.loads(args.reward) == card["config"]["reward"]


def _check_policy_train_command(argv: list[str], card: dict, path: Path) -> None:
    from crowdnav_geo.cli import build_parser
    from crowdnav_geo.policies.cli import _config

    args = build_parser().parse_args(argv[1:])
    assert args.name == path.parent.name
    assert (args.env, args.seed, args.n_envs, args.timesteps) == (
        card["env_id"],
        card["seed"],
        card["n_envs"],
        card["total_timesteps"],
    )
    assert json.loads(args.algo_kwargs or "{}") == card["algo_kwargs"]
    config = _config(str(REPO / args.config) if args.config else None)
    if args.forecaster:
        config.setdefault("forecast", {})["name"] = args.forecaster
    assert config == card["config"]


@pytest.mark.parametrize("path", CARDS, ids=lambda p: p.parent.name)
def test_card_evaluation_has_enough_episodes_and_intervals(path: Path) -> None:
    evaluation = json.loads(path.read_text())["eval"]
    metrics = evaluation["metrics"]
    n = evaluation["episodes"]
    assert n >= 200 and metrics["episodes"] == n
    assert shlex.split(evaluation["command"])[:3] == ["crowdgeo", "policy", "evaluate"]
    for rate in ("success", "collision", "timeout"):
        low, high = wilson_interval(round(metrics[f"{rate}_rate"] * n), n)
        assert metrics[f"{rate}_ci"] == pytest.approx([low, high])


def test_readme_quotes_the_agents_measured_success() -> None:
    readme = (REPO / "README.md").read_text()
    for path in CARDS:
        evaluation = json.loads(path.read_text())["eval"]
        metrics = evaluation["metrics"]
        low, high = metrics["success_ci"]
        quoted = f"{metrics['success_rate']:.3f} [{low:.3f}, {high:.3f}]"
        assert quoted in readme, f"README should quote {path.parent.name}: {quoted}"
        assert f"{evaluation['episodes']} episodes" in readme
