from __future__ import annotations

import gymnasium as gym
import numpy as np

import crowdnav_geo  # noqa: F401
from crowdnav_geo.envs.config import make_env_config
from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.observation import CrowdObservation
from crowdnav_geo.envs.state import CrowdState
from crowdnav_geo.policies import GoalSeekingPlanner, PredictivePlanner, evaluate_planner


def observation_with_human_ahead(forecast_offset):
    """Robot at the origin, goal 4 m ahead in +x, a human 1 m ahead predicted to move by offset."""
    state = CrowdState.build(
        robot_position=np.zeros(2),
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        preferred_speed=1.0,
        heading=0.0,
        goal=np.array([4.0, 0.0]),
        human_positions=np.array([[1.2, 0.0]]),
        human_velocities=np.zeros((1, 2)),
        human_radii=np.array([0.3]),
        human_present=np.ones(1, bool),
    )
    forecast = HumanForecast.empty(1)
    steps = np.arange(1, 13)[:, None] / 12.0
    forecast.mean[:, 0] = np.array([1.2, 0.0]) + steps * np.asarray(forecast_offset)
    forecast.sigma[:] = 0.05
    forecast.mask[:] = True
    return CrowdObservation(make_env_config()).observe(state, forecast)


def test_planner_avoids_a_pedestrian_ahead():
    action = PredictivePlanner().act(observation_with_human_ahead([0.0, 0.0]))
    assert np.hypot(*action) <= 1.0 + 1e-6
    assert abs(action[1]) > 0.1  # it steers around rather than straight into the person
    goal_action = GoalSeekingPlanner().act(observation_with_human_ahead([0.0, 0.0]))
    np.testing.assert_allclose(goal_action, [1.0, 0.0])


def test_planner_uses_the_forecast():
    """A pedestrian predicted to walk off to +y should push the robot towards -y, and vice versa."""
    up = PredictivePlanner().act(observation_with_human_ahead([0.0, 3.0]))
    down = PredictivePlanner().act(observation_with_human_ahead([0.0, -3.0]))
    assert up[1] < 0.0 < down[1]


def test_predictive_planner_beats_goal_seeking_on_collisions():
    env = gym.make("CrowdGeo-v0", config={"num_humans": 10})
    predictive, _ = evaluate_planner(env, PredictivePlanner().act, episodes=6, seed=100)
    goal, _ = evaluate_planner(env, GoalSeekingPlanner().act, episodes=6, seed=100)
    env.close()
    assert predictive["collision_rate"] <= goal["collision_rate"]
    assert predictive["success_rate"] >= 0.5
    assert predictive["forecast_pairs_scored"] > 0


def test_sb3_ppo_smoke():
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = gym.make(
        "CrowdGeo-v0", config={"num_humans": 5, "forecast": {"name": "constant_velocity"}}
    )
    model = PPO(
        "MultiInputPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu"
    )
    model.learn(total_timesteps=256)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    env.close()


def test_attention_extractor_ignores_empty_slots():
    import torch

    from crowdnav_geo.policies.extractors import CrowdAttentionExtractor

    torch.manual_seed(0)
    env = gym.make(
        "CrowdGeo-v0", config={"num_humans": 3, "forecast": {"name": "constant_velocity"}}
    )
    obs, _ = env.reset(seed=0)
    extractor = CrowdAttentionExtractor(env.observation_space, hidden=16)
    batch = {k: torch.as_tensor(v)[None] for k, v in obs.items()}
    features = extractor(batch)
    assert features.shape == (1, 32)
    noisy = {k: v.clone() for k, v in batch.items()}
    noisy["humans"].view(1, 10, 6)[:, 3:] = 5.0  # garbage in the empty slots 3..9
    torch.testing.assert_close(extractor(noisy), features)
    env.close()


def test_ppo_with_the_attention_extractor():
    import torch
    from stable_baselines3 import PPO

    from crowdnav_geo.policies.extractors import CrowdAttentionExtractor

    torch.set_num_threads(1)
    env = gym.make("CrowdGeo-v0", config={"num_humans": 4, "forecast": {"name": "none"}})
    kwargs = {"features_extractor_class": CrowdAttentionExtractor}
    model = PPO(
        "MultiInputPolicy",
        env,
        n_steps=64,
        batch_size=32,
        n_epochs=1,
        seed=0,
        device="cpu",
        policy_kwargs=kwargs,
    )
    model.learn(total_timesteps=64)
    env.close()


def test_sb3_batched_vec_env_matches_dummy_vec_env():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from crowdnav_geo.envs.sb3_vec_env import BatchedForecastDummyVecEnv

    config = {"num_humans": 4, "time_limit": 3.0}
    batched = BatchedForecastDummyVecEnv(2, config=config)
    plain = DummyVecEnv([lambda: gym.make("CrowdGeo-v0", config=config) for _ in range(2)])
    batched.seed(5)
    plain.seed(5)
    obs_a, obs_b = batched.reset(), plain.reset()
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(12):
        for key in obs_a:
            np.testing.assert_allclose(obs_a[key], obs_b[key], atol=1e-5)
        act = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        obs_a, rew_a, done_a, info_a = batched.step(act)
        obs_b, rew_b, done_b, info_b = plain.step(act)
        np.testing.assert_allclose(rew_a, rew_b, atol=1e-5)
        np.testing.assert_array_equal(done_a, done_b)
        for i in np.flatnonzero(done_a):
            ended += 1
            assert "terminal_observation" in info_a[i]
            assert info_a[i]["TimeLimit.truncated"] == info_b[i]["TimeLimit.truncated"]
    assert ended >= 2  # 3 s episodes: both envs reset at least once
    batched.close()
    plain.close()


def test_flattened_observation_trains_an_mlp_policy():
    import torch
    from stable_baselines3 import PPO

    from crowdnav_geo.envs import FlattenCrowdObservation

    torch.set_num_threads(1)
    env = FlattenCrowdObservation(
        gym.make("CrowdGeo-v0", config={"num_humans": 3, "forecast": {"name": "none"}})
    )
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=64)
    obs, _ = env.reset(seed=1)
    assert env.action_space.contains(model.predict(obs, deterministic=True)[0])
    env.close()


def test_waypoint_goes_through_the_door():
    from crowdnav_geo.policies.waypoints import waypoint

    # a wall at x = 1 m with a door between y = -0.8 and 0.8; the goal is behind the wall
    walls = np.array([[[1.0, -5.0], [1.0, -0.8]], [[1.0, 0.8], [1.0, 5.0]]])
    goal = np.array([3.0, 3.0])
    point = waypoint(goal, walls, clearance=0.5)
    assert abs(point[1]) < 0.8 and 0.3 < point[0] < 2.0  # at the door, not at the goal
    np.testing.assert_array_equal(waypoint(np.array([0.5, 2.0]), walls, 0.5), [0.5, 2.0])


def test_planner_crosses_an_empty_doorway():
    env = gym.make("CrowdGeo-Doorway-v0", config={"num_humans": 0, "forecast": {"name": "none"}})
    summary, _ = evaluate_planner(env, PredictivePlanner().act, episodes=4, seed=4)
    assert summary["success_rate"] >= 0.75 and summary["collision_rate"] == 0.0
    env.close()
