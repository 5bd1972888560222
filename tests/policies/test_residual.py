"""Residual actions over a base planner, the true-future intrusion ratio, and training budgets."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest

import crowdnav_geo  # noqa: F401
from crowdnav_geo.cli import main
from crowdnav_geo.envs.action import InvalidActionError
from crowdnav_geo.envs.metrics import EpisodeMetrics, intrusion_steps_ahead
from crowdnav_geo.envs.state import CrowdState
from crowdnav_geo.errors import ConfigError
from crowdnav_geo.policies import make_planner

RESIDUAL = {"action": {"type": "residual", "base_planner": "goal"}, "forecast": {"name": "none"}}


def _positions(env: gym.Env, actions, seed: int = 3) -> list[np.ndarray]:
    env.reset(seed=seed)
    out = []
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        out.append(env.unwrapped.sim.robots.positions[0].copy())  # type: ignore[attr-defined]
        if terminated or truncated:
            break
    return out


def test_zero_residual_replays_the_base_planner_exactly():
    residual = gym.make("CrowdGeo-CrowdNav-v0", config=RESIDUAL)
    plain = gym.make("CrowdGeo-CrowdNav-v0", config={"forecast": {"name": "none"}})
    planner = make_planner("goal")
    observation, _ = residual.reset(seed=3)
    assert residual.observation_space.contains(observation)
    assert "base_action" in observation and "base_action" not in plain.observation_space.spaces
    ours = _positions(residual, [np.zeros(2)] * 20)
    obs, _ = plain.reset(seed=3)
    theirs = []
    for _ in range(len(ours)):
        obs, *_ = plain.step(planner.act(obs))
        theirs.append(plain.unwrapped.sim.robots.positions[0].copy())  # type: ignore[attr-defined]
    np.testing.assert_allclose(ours, theirs)


def test_residual_moves_the_robot_off_the_base_action():
    env = gym.make("CrowdGeo-CrowdNav-v0", config=RESIDUAL)
    base = _positions(env, [np.zeros(2)] * 4)
    nudged = _positions(env, [np.array([1.0, 0.0])] * 4)
    assert nudged[-1][0] > base[-1][0] + 0.2  # +0.5 of the preferred speed along x, 1 s


def test_residual_base_planner_takes_config_overrides():
    action = {"type": "residual", "base_planner": "mpc"}
    options = {"intrusion_weight": 5.0, "num_samples": 4}
    config = {"action": {**action, "base_planner_options": options}, "forecast": {"name": "none"}}
    env = gym.make("CrowdGeo-CrowdNav-v0", config=config)
    planner = env.unwrapped._base_planner  # type: ignore[attr-defined]
    assert planner.config.intrusion_weight == 5.0 and planner.config.num_samples == 4
    env.reset(seed=0)
    env.step(np.zeros(2))
    bad = {"action": {**action, "base_planner_options": {"intrusion_wieght": 5.0}}}
    with pytest.raises(ConfigError, match="intrusion_weight"):
        gym.make("CrowdGeo-CrowdNav-v0", config=bad)


def test_residual_bad_input_is_named():
    env = gym.make("CrowdGeo-CrowdNav-v0", config=RESIDUAL)
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    for action, match in (({"residual_scale": 0}, "residual_scale"), ({"base_planner": "x"}, "x")):
        with pytest.raises(ConfigError, match=match):
            gym.make("CrowdGeo-CrowdNav-v0", config={"action": {"type": "residual", **action}})
    from crowdnav_geo.envs.multi_robot_env import CrowdGeoParallelEnv

    with pytest.raises(ConfigError, match="single-robot"):
        CrowdGeoParallelEnv(config={"action": {"type": "residual"}})


def _state(robot: tuple[float, float], humans: list[tuple[float, float]]) -> CrowdState:
    n = len(humans)
    return CrowdState.build(
        robot_position=np.array(robot, float),
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        preferred_speed=1.0,
        heading=0.0,
        goal=np.array([0.0, 10.0]),
        human_positions=np.array(humans, float).reshape(n, 2),
        human_velocities=np.zeros((n, 2)),
        human_radii=np.full(n, 0.3),
        human_present=np.ones(n, bool),
    )


def test_intrusion_ratio_scores_the_true_future_over_1_25_s():
    assert intrusion_steps_ahead(0.25) == 5 and intrusion_steps_ahead(0.4) == 3
    metrics = EpisodeMetrics(0.2, 0.25)
    # the robot waits at the origin; a human walks towards it and is within 0.6 m only at step 6
    human_x = [3.0, 2.5, 2.0, 1.5, 1.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
    states = [_state((0.0, 0.0), [(x, 0.0)]) for x in human_x]
    for previous, state in itertools.pairwise(states):
        metrics.record_step(previous, state, intruded=False)
    summary = metrics.summary("timeout", 2.5)
    # steps 1..5 start from states 0..4, whose next 5 states include state 5 (x = 0.5): intruded
    assert summary["intrusion_ratio"] == pytest.approx(5 / 10)
    assert summary["forecast_intrusion_ratio"] == 0.0


def test_intrusion_ratio_is_scored_without_a_forecaster():
    env = gym.make("CrowdGeo-CrowdNavPP-v0", config={"forecast": {"name": "none"}})
    env.reset(seed=10_001)
    goal = make_planner("goal")
    obs, _ = env.reset(seed=10_001)
    info: dict = {}
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(goal.act(obs))
        done = terminated or truncated
    assert info["episode_metrics"]["intrusion_ratio"] > 0.0  # straight through 20 humans


def test_train_cli_rejects_bad_budgets_and_kwargs(capsys):
    assert main(["policy", "train", "--max-minutes", "0"]) == 2
    assert "--max-minutes" in capsys.readouterr().err
    assert main(["policy", "train", "--algo-kwargs", "{not json"]) == 2
    assert "--algo-kwargs" in capsys.readouterr().err
    assert main(["policy", "train", "--algo-kwargs", "[1]"]) == 2
    assert "JSON object" in capsys.readouterr().err


def test_training_stops_at_its_wall_clock_budget(tmp_path):
    from crowdnav_geo.policies.training import train_agent

    card = train_agent(
        tmp_path / "budget",
        env_id="CrowdGeo-CrowdNav-v0",
        config=RESIDUAL,
        total_timesteps=100_000,
        n_envs=2,
        eval_episodes=0,
        checkpoint_every=0,
        progress=False,
        tensorboard=False,
        max_seconds=1e-3,
        algo_kwargs={"n_steps": 16, "batch_size": 16, "policy_kwargs": {"log_std_init": -1.0}},
    )
    assert card["stopped_at_time_limit"] and card["timesteps_done"] < 100_000
    assert (tmp_path / "budget" / "model.zip").is_file()


def test_residual_agent_cards_pin_their_base_planner(tmp_path):
    import json
    import shutil

    from crowdnav_geo.policies.training import (
        AGENTS_DIR,
        agent_policy,
        base_planner_config,
        same_base_planner,
    )

    shipped = AGENTS_DIR / "ppo_residual_mpc_crowdnav_gnn"
    card = json.loads((shipped / "card.json").read_text())
    current = base_planner_config(card["env_id"], card["config"])
    assert current is not None and same_base_planner(card["base_planner_config"], current)
    # a field added since (absent from the card) matches only at its default
    assert same_base_planner({**current, "intrusion_weight": 0.0}, current)
    assert not same_base_planner(card["base_planner_config"], {**current, "intrusion_weight": 20.0})
    assert not same_base_planner({**current, "retired_field": 1}, current)
    copy = tmp_path / "agent"
    shutil.copytree(shipped, copy, ignore=shutil.ignore_patterns("tb", "checkpoints"))
    card["base_planner_config"]["velocity_blend"] = 0.0
    (copy / "card.json").write_text(json.dumps(card))
    with pytest.warns(UserWarning, match="base planner"):
        agent_policy(copy, card["env_id"])
