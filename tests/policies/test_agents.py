"""Every shipped agent card loads and its policy runs on the exact env id it names."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.errors import CheckpointError
from crowdnav_geo.policies import run_episode
from crowdnav_geo.policies.training import load_agent

AGENTS = Path(__file__).resolve().parents[2] / "agents"
CARDS = sorted(AGENTS.glob("*/card.json"))


def test_agents_are_shipped():
    assert CARDS, f"no agent cards under {AGENTS}"


@pytest.mark.parametrize("card_path", CARDS, ids=[p.parent.name for p in CARDS])
def test_agent_card_loads_and_runs(card_path):
    model, card = load_agent(card_path.parent)
    for key in ("env_id", "config", "seed", "command", "versions", "eval"):
        assert key in card
    env = gym.make(card["env_id"], config=card["config"])
    summary = run_episode(env, lambda obs: model.predict(obs, deterministic=True)[0], seed=0)
    assert summary["steps"] >= 1
    env.close()


def test_loading_an_agent_runs_torch_on_one_thread():
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        load_agent(CARDS[0].parent)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_missing_agent_files_are_reported(tmp_path):
    with pytest.raises(CheckpointError, match=r"card\.json"):
        load_agent(tmp_path)
