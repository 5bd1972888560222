"""Planner registry, the anchors' protocol ids, evaluate_policy and the policy CLI."""

from __future__ import annotations

import json
import shlex
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.cli import main
from crowdnav_geo.envs.config import make_env_config
from crowdnav_geo.errors import CheckpointError, ConfigError
from crowdnav_geo.policies import available_planners, make_planner
from crowdnav_geo.policies.evaluation import evaluate_policy
from tests.policies.test_planner import observation_with_human_ahead

PLANNER_NAMES = ("goal", "mpc", "mpc_intrusion", "orca", "predictive", "social_force")


def test_registry_lists_every_planner_and_rejects_unknown_names():
    assert set(PLANNER_NAMES) <= set(available_planners())
    with pytest.raises(ConfigError, match="predictive"):
        make_planner("predictiv")
    with pytest.raises(ConfigError, match="num_sampels"):
        make_planner("mpc", num_sampels=3)


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_planners_act_in_the_unit_disc_and_avoid_a_person_ahead(name):
    planner = make_planner(name)
    planner.reset()
    action = planner.act(observation_with_human_ahead([0.0, 0.0]))
    assert action.shape == (2,) and action.dtype == np.float32
    assert np.hypot(*action) <= 1.0 + 1e-6
    if name != "goal":  # everyone but the goal-seeker deviates or slows for the person 1.2 m ahead
        assert abs(action[1]) > 0.05 or action[0] < 0.9


def test_mpc_uses_the_forecast_spread():
    """A wide forecast ellipse across the path makes the MPC keep farther off than a tight one."""
    planner = make_planner("mpc")
    tight = observation_with_human_ahead([0.0, 0.0])
    wide = {k: v.copy() for k, v in tight.items()}
    forecasts = wide["forecasts"].reshape(-1, 12, 5)
    forecasts[0, :, 2:4] = 0.8
    costs_tight = planner.costs(tight, planner.sequences(tight))
    planner.reset()
    costs_wide = planner.costs(wide, planner.sequences(wide))
    assert costs_wide.min() > costs_tight.min()


def test_mpc_intrusion_term_marks_where_a_human_will_soon_be():
    """Standing where a human walks within the next 1.25 s costs; where it has been does not."""
    planner = make_planner("mpc", intrusion_weight=10.0)
    times = planner._future_times  # [T + L] s
    checks = planner._times.shape[0]
    future = np.stack([np.ones_like(times), -1.0 + times], axis=-1)[None]  # x = 1, up at 1 m/s
    ahead_of_it = np.broadcast_to([1.0, 0.5], (1, checks, 2)).astype(np.float32)
    behind_it = np.broadcast_to([1.0, -1.5], (1, checks, 2)).astype(np.float32)
    contact = np.full((1, 1, 1, 1), 0.6, np.float32)
    depth = planner._intrusion(ahead_of_it, future, contact)[0]  # [T]
    # the discs overlap while the human's y is in (-0.1, 1.1), i.e. for t in (0.9, 2.1) s; the
    # term looks 0.2-1.2 s ahead of each check
    assert (depth[planner._times < 1.85] > 0.0).all()
    assert (depth[planner._times > 1.95] == 0.0).all()  # it has passed
    assert (planner._intrusion(behind_it, future, contact) == 0.0).all()
    # the term only adds cost, and is off by default
    observation = observation_with_human_ahead([0.0, 0.0])
    sequences = planner.sequences(observation)
    plain = make_planner("mpc")
    assert plain._ahead == 0 and planner._ahead == round(1.25 / planner._step)
    assert (planner.costs(observation, sequences) >= plain.costs(observation, sequences)).all()
    with pytest.raises(ValueError, match="intrusion"):
        make_planner("mpc", intrusion_weight=-1.0)


def test_mpc_is_deterministic_after_reset():
    env = gym.make("CrowdGeo-CrowdNav-v0", config={"forecast": {"name": "constant_velocity"}})
    runs = []
    for _ in range(2):
        result = evaluate_policy(
            make_planner("mpc", num_samples=8),
            "CrowdGeo-CrowdNav-v0",
            episodes=2,
            forecaster="constant_velocity",
        )
        runs.append([e["steps"] for e in result["per_episode"]])
    assert runs[0] == runs[1]
    env.close()


def test_protocol_ids_follow_the_anchors():
    crowdnav = make_env_config("crowdnav")
    assert (crowdnav.num_humans, crowdnav.dt, crowdnav.time_limit) == (5, 0.25, 25.0)
    assert crowdnav.crowd["behavior"] == "orca" and crowdnav.crowd["robot_visible"] is False
    plus = make_env_config("crowdnav_pp")
    assert (plus.num_humans, plus.dt, plus.time_limit) == (20, 0.25, 50.0)
    assert plus.observation.sensor_range == 5.0
    assert plus.crowd["layout"]["circle_radius"] == pytest.approx(6 * 2**0.5)
    assert plus.crowd["orca"]["random_goal_changes"] is True


def test_sensor_range_hides_far_humans_and_forecasts_stay_on_frames():
    env = gym.make("CrowdGeo-CrowdNavPP-v0", config={"forecast": {"name": "constant_velocity"}})
    observation, _ = env.reset(seed=10_000)
    humans = observation["humans"].reshape(20, 6)
    shown = observation["human_mask"] > 0.5
    assert np.all(np.hypot(humans[shown, 0], humans[shown, 1]) <= 5.0 + 1e-5)
    unwrapped = env.unwrapped
    due = []
    for _ in range(8):  # 2 s of 0.25 s steps: frames (0.4 s) are recorded on 5 of them
        env.step(np.zeros(2, np.float32))
        due.append(unwrapped._forecast_due)
    assert sum(due) == 5
    env.close()


def test_evaluate_policy_reports_wilson_intervals_on_the_test_set():
    result = evaluate_policy("goal", "CrowdGeo-CrowdNav-v0", episodes=3, forecaster="none")
    assert result["first_seed"] == 10_000 and result["episodes"] == 3
    low, high = result["metrics"]["success_ci"]
    assert 0.0 <= low <= result["metrics"]["success_rate"] <= high <= 1.0
    with pytest.raises(ConfigError, match="episodes"):
        evaluate_policy("goal", "CrowdGeo-CrowdNav-v0", episodes=0)


def test_cli_evaluate_out_keeps_every_episode_and_the_command(tmp_path, capsys):
    out = tmp_path / "result.json"
    argv = ["policy", "evaluate", "--planner", "goal", "--episodes", "2", "--no-progress"]
    assert main([*argv, "--forecaster", "none", "--out", str(out)]) == 0
    capsys.readouterr()
    data = json.loads(out.read_text())
    assert data["episodes"] == 2 and len(data["per_episode"]) == 2
    assert data["training_seed"] is None and data["first_seed"] == 10_000
    # the command given to main, not the test runner's own argv
    assert data["command"] == shlex.join(
        ["crowdgeo", *argv, "--forecaster", "none", "--out", str(out)]
    )
    assert {"success", "collision"} <= set(data["per_episode"][0])
    direct = evaluate_policy("goal", "CrowdGeo-CrowdNav-v0", episodes=2, forecaster="none")
    assert [e["success"] for e in data["per_episode"]] == [
        e["success"] for e in direct["per_episode"]
    ]


def test_cli_bad_input_is_a_clean_error(capsys):
    assert main(["policy", "evaluate", "--planner", "predictiv", "--episodes", "1"]) == 2
    assert "Did you mean 'predictive'" in capsys.readouterr().err
    assert main(["policy", "evaluate", "--planner", "goal", "--episodes", "0"]) == 2
    assert "--episodes" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["policy", "train", "--algo", "dqn"])
    assert "invalid choice" in capsys.readouterr().err


def test_cli_evaluates_a_planner_as_json(capsys):
    args = ["policy", "evaluate", "--planner", "orca", "--env", "CrowdGeo-CrowdNav-v0"]
    assert main([*args, "--episodes", "2", "--forecaster", "none", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["policy"] == "orca" and len(result["per_episode"]) == 2


@pytest.fixture(scope="module")
def tiny_agent(tmp_path_factory):
    from crowdnav_geo.policies.training import train_agent

    out = tmp_path_factory.mktemp("agents") / "tiny"
    card = train_agent(
        out,
        env_id="CrowdGeo-CrowdNav-v0",
        forecaster="constant_velocity",
        total_timesteps=64,
        n_envs=2,
        eval_episodes=2,
        checkpoint_every=32,
        progress=False,
        tensorboard=False,
        algo_kwargs={"n_steps": 32, "batch_size": 32},
    )
    return out, card


def test_train_agent_writes_a_card_and_a_resumable_checkpoint(tiny_agent):
    out, card = tiny_agent
    for key in ("env_id", "config", "seed", "forecaster", "command", "versions", "train_seconds"):
        assert key in card
    assert card["forecaster"] == "constant_velocity"
    assert card["eval"]["episodes"] == 2 and "success_ci" in card["eval"]["metrics"]
    assert list((out / "checkpoints").glob("step_*.zip"))


def test_agent_mismatches_and_corrupt_models_fail_before_any_step(tiny_agent, tmp_path):
    out, _ = tiny_agent
    with pytest.raises(CheckpointError, match="CrowdGeo-CrowdNav-v0"):
        evaluate_policy(out, "CrowdGeo-CrowdNavPP-v0", episodes=1)
    with pytest.raises(CheckpointError, match="forecaster"):
        evaluate_policy(out, "CrowdGeo-CrowdNav-v0", episodes=1, forecaster="oracle")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "card.json").write_text((out / "card.json").read_text())
    data = (out / "model.zip").read_bytes()
    (broken / "model.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="model"):
        evaluate_policy(broken, "CrowdGeo-CrowdNav-v0", episodes=1)
    with zipfile.ZipFile(broken / "model.zip", "w") as archive:
        archive.writestr("data", "not a model")
    with pytest.raises(CheckpointError, match="model"):
        evaluate_policy(broken, "CrowdGeo-CrowdNav-v0", episodes=1)
