"""The env's gnn takes the shipped weights that match its crowd, and checks given checkpoints."""

import json
import shutil

import gymnasium as gym
import pytest

import crowdnav_geo  # noqa: F401  (registers the ids)
from crowdnav_geo.errors import CheckpointError
from crowdnav_geo.forecast.gnn_forecaster import loop_weights_path, weights_card


def _checkpoint(env) -> str:
    return str(env.unwrapped._forecaster.checkpoint)


@pytest.mark.parametrize(
    ("env_id", "config", "weight_set"),
    [
        ("CrowdGeo-v0", {"num_humans": 5}, "social_force"),
        ("CrowdGeo-v0", {"num_humans": 5, "crowd": {"behavior": "orca"}}, "orca"),
        ("CrowdGeo-Replay-v0", {}, "eth_ucy"),
    ],
)
def test_gnn_weights_follow_the_crowd(env_id, config, weight_set, data_root) -> None:
    env = gym.make(env_id, config=config)
    assert _checkpoint(env) == str(loop_weights_path(weight_set))
    card = weights_card(loop_weights_path(weight_set))
    assert card is not None and card["behavior"] == weight_set
    assert card["forecaster"] == "gnn_loop" and card["frame_period"] == 0.4


def test_paper_network_stays_available_by_name() -> None:
    env = gym.make("CrowdGeo-v0", config={"num_humans": 5, "forecast": {"name": "gnn_paper"}})
    assert env.unwrapped._forecaster.model.config.residual_cv is False
    env.reset(seed=0)


def test_checkpoint_of_another_crowd_warns_and_another_period_fails(tmp_path) -> None:
    source = loop_weights_path("social_force")
    weights = tmp_path / "weights.pt"
    shutil.copy(source, weights)
    card = weights_card(source)
    (tmp_path / "card.json").write_text(json.dumps(card))
    config = {
        "num_humans": 5,
        "crowd": {"behavior": "orca"},
        "forecast": {"checkpoint": str(weights)},
    }
    with pytest.warns(UserWarning, match="'social_force' crowds, used on 'orca' crowds"):
        gym.make("CrowdGeo-v0", config=config)
    (tmp_path / "card.json").write_text(json.dumps({**card, "frame_period": 0.25}))
    with pytest.raises(CheckpointError, match=r"0\.25 s apart"):
        gym.make("CrowdGeo-v0", config=config)
