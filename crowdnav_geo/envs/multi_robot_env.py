"""``CrowdGeoParallelEnv``: several robots in one crowd, as a PettingZoo ``ParallelEnv``."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from crowdnav_geo.envs.action import make_action_type
from crowdnav_geo.envs.config import (
    OBS_FRAMES,
    PRED_FRAMES,
    EnvConfig,
    crowd_config,
    make_env_config,
)
from crowdnav_geo.envs.forecasting import (
    ENV_FORECASTERS,
    HumanForecast,
    env_forecaster,
    fill_history,
    oracle_forecast,
    predict_batch,
)
from crowdnav_geo.envs.guards import check_forecast, check_observation
from crowdnav_geo.envs.metrics import EpisodeMetrics, frames_seen
from crowdnav_geo.envs.observation import Observation, make_observation_type
from crowdnav_geo.envs.reward import reward_terms, total_reward
from crowdnav_geo.envs.state import CrowdState
from crowdnav_geo.envs.wrappers import DictFlattener
from crowdnav_geo.errors import ConfigError, SimulationError

ROBOT_FEATURES = ("dx", "dy", "vx", "vy", "radius")


class CrowdGeoParallelEnv(ParallelEnv[str, Observation, Any]):
    """``num_robots`` robots, each with its own goal, crossing one simulated crowd.

    Every agent (``robot_0`` ... ``robot_{R-1}``) gets the single-robot observation of
    :class:`~crowdnav_geo.envs.crowd_env.CrowdGeoEnv` (its K nearest humans and their forecasts,
    one crowd forecast shared by all agents) plus ``robots`` [(R - 1) * 5]: the other robots' dx,
    dy, vx, vy, radius relative to it, in agent order (zeros for robots that are done). Actions,
    rewards and episode ends are the single-robot ones, per agent; a robot-robot contact is a
    collision for both. An agent that is done leaves ``agents`` and its robot stands still.

    At the time limit every live agent is truncated, including one that also terminates (reaches
    its goal or collides) on that step: its ``terminated`` and ``truncated`` are then both True,
    so the step that empties ``agents`` always has every flag of one kind set (RLlib's
    ``__all__`` flags) and the episode end is unambiguous for every agent.

    ``flat_observation=True`` gives every agent one ``Box`` instead of the ``Dict`` (its keys
    concatenated in order, as :class:`~crowdnav_geo.envs.wrappers.FlattenCrowdObservation` does
    for the single-robot env), for clients that need Box spaces (SuperSuit's ``black_death_v3``,
    RLlib's default encoders).

    Args:
        num_robots: R >= 1.
        config: :class:`~crowdnav_geo.envs.config.EnvConfig` overrides.
        preset: Base config (see :data:`~crowdnav_geo.envs.config.PRESETS`).
        render_mode: None or ``"rgb_array"`` (draws the crowd with robot_0).
        flat_observation: Observations as one float32 ``Box`` per agent instead of a ``Dict``.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "name": "crowdgeo_parallel_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 10,
    }

    def __init__(
        self,
        num_robots: int = 3,
        config: Mapping[str, Any] | EnvConfig | None = None,
        preset: str = "circle_crossing",
        render_mode: str | None = None,
        flat_observation: bool = False,
    ) -> None:
        if num_robots < 1:
            raise ConfigError(f"num_robots must be >= 1, got {num_robots}")
        self.config: EnvConfig = make_env_config(preset, config)
        self.num_robots = num_robots
        self.render_mode = render_mode
        self.possible_agents = [f"robot_{i}" for i in range(num_robots)]
        self.agents: list[str] = []
        self._observation_type = make_observation_type(self.config)
        if self.config.action.type == "residual":
            raise ConfigError(
                "action.type 'residual' is single-robot only (one base planner per env); "
                "use 'holonomic' here"
            )
        self._action_type = make_action_type(self.config)
        crowd_space = self._observation_type.space()
        assert isinstance(crowd_space, spaces.Dict)
        r, v = self.config.observation.range, self.config.observation.max_speed
        one = np.array([r, r, v, v, 2.0], np.float32)
        others = max(num_robots - 1, 1)
        self._robot_low = np.tile(np.array([-r, -r, -v, -v, 0.0], np.float32), others)
        self._robot_high = np.tile(one, others)
        self._space = spaces.Dict(
            {
                **crowd_space.spaces,
                "robots": spaces.Box(self._robot_low, self._robot_high, dtype=np.float32),
            }
        )
        self._flatten = DictFlattener(self._space) if flat_observation else None
        self._agent_space: spaces.Space[Any] = (
            self._space if self._flatten is None else self._flatten.space
        )
        self._action_space = self._action_type.space()
        from crowdnav_geo.crowd import CrowdSimulation

        self._crowd_config = crowd_config(self.config, num_robots)
        self._make_sim = CrowdSimulation
        self.sim = CrowdSimulation(self._crowd_config)
        name, checkpoint = self.config.forecast.name, self.config.forecast.checkpoint
        crowd = self._crowd_config
        self._forecaster = (
            None
            if name in ENV_FORECASTERS
            else env_forecaster(name, checkpoint, crowd.scenario, crowd.behavior)
        )
        self._np_random, _ = seeding.np_random(None)
        self._renderer: Any = None

    # ------------------------------------------------------------------ spaces (cached)
    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """The same space for every agent, built once (the same object on every call).

        A ``Dict`` (the single-robot keys plus ``robots``), or its flat ``Box`` with
        ``flat_observation=True``.
        """
        return self._agent_space

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """The single-robot action space, built once."""
        return self._action_space

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Observation], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` seeds the world's generator.

        ``options`` are ignored (PettingZoo's API test passes arbitrary ones); the config is fixed
        at construction.
        """
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        if self.config.scenario.startswith("replay"):  # see CrowdGeoEnv._begin_episode
            self.sim = self._make_sim(self._crowd_config)
        self.sim.reset(self._np_random, num_robots=self.num_robots)
        self.agents = list(self.possible_agents)
        robots = self.sim.robots
        offsets = robots.goals - robots.positions
        self._headings = [math.atan2(dy, dx) for dx, dy in offsets]
        self._steps = 0
        self._states = [self._snapshot(i) for i in range(self.num_robots)]
        self._metrics = [
            EpisodeMetrics(self.config.reward.discomfort_distance, self.config.dt)
            for _ in range(self.num_robots)
        ]
        self._forecast = self._compute_forecast()
        seen = frames_seen(self.sim.history.last(OBS_FRAMES)[1])
        for metrics in self._metrics:
            metrics.record_forecast(self._forecast, seen)
        observations = {agent: self._observe(i) for i, agent in enumerate(self.agents)}
        infos: dict[str, dict[str, Any]] = {agent: {} for agent in self.agents}
        return observations, infos

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, Observation],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Step every live agent; agents without an action (or done ones) stand still."""
        if not self.agents:
            raise gym.error.ResetNeeded("every agent is done; call reset()")
        velocities = np.zeros((self.num_robots, 2))
        live = [self.possible_agents.index(agent) for agent in self.agents]
        for i in live:
            agent = self.possible_agents[i]
            if agent in actions:
                vx, vy, self._headings[i] = self._action_type.velocity(
                    actions[agent], self._headings[i]
                )
                velocities[i] = vx, vy
        try:
            collisions = self.sim.step(velocities)
        except SimulationError as error:
            self.agents = []
            raise SimulationError(f"step {self._steps + 1}: {error}") from error
        self._steps += 1
        previous = self._states
        self._states = [self._snapshot(i) for i in range(self.num_robots)]
        hit = np.zeros(self.num_robots, dtype=bool)
        for c in collisions:
            if c.kind in ("robot-human", "robot-wall"):
                hit[c.a] = True
            elif c.kind == "robot-robot":
                hit[c.a] = hit[c.b] = True
        frame_due = self._steps % self.config.steps_per_frame == 0
        if frame_due:
            humans = self.sim.humans
            for metrics in self._metrics:
                metrics.record_frame(humans.positions, humans.present)
            self._forecast = self._compute_forecast()
            seen = frames_seen(self.sim.history.last(OBS_FRAMES)[1])
            for metrics in self._metrics:
                metrics.record_forecast(self._forecast, seen)
        observations, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        timeout = self._steps >= self.config.max_steps
        for i in live:
            agent = self.possible_agents[i]
            state = self._states[i]
            success = not hit[i] and state.goal_distance <= self.config.goal_tolerance
            terms = reward_terms(
                state,
                previous[i].goal_distance,
                self._forecast,
                success=success,
                collision=bool(hit[i]),
                dt=self.config.dt,
                config=self.config.reward,
            )
            self._metrics[i].record_step(previous[i], state, terms["intrusion"] < 0.0)
            observations[agent] = self._observe(i)
            rewards[agent] = total_reward(terms, self.config.reward)
            terminations[agent] = bool(hit[i]) or success
            truncations[agent] = timeout  # every live agent at the limit (see class docstring)
            info: dict[str, Any] = {
                "rewards": terms,
                "is_success": success,
                "collision": bool(hit[i]),
                "timeout": timeout and not terminations[agent],
                **self._metrics[i].step_info(),
            }
            if terminations[agent] or truncations[agent]:
                outcome = "collision" if hit[i] else "success" if success else "timeout"
                # the outcome names why it ended: a goal reached at the limit is a success
                info["episode_metrics"] = self._metrics[i].summary(outcome, float(self.sim.time))
            infos[agent] = info
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the crowd with robot_0's view (other robots are not drawn)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        if self._renderer is None:
            from crowdnav_geo.rendering import CrowdRenderer

            self._renderer = CrowdRenderer(self.render_mode, fps=self.metadata["render_fps"])
        state = self._states[0]
        trails, present = self.sim.history.last(self.config.trail_frames)
        scene = {
            "walls": self.sim.walls,
            "humans": state.human_positions,
            "human_radii": state.human_radii,
            "human_present": state.human_present,
            "trails": trails,
            "trail_present": present,
            "robot": state.robot_position,
            "robot_radius": state.robot_radius,
            "heading": state.heading,
            "goal": state.goal,
            "goal_tolerance": self.config.goal_tolerance,
            "forecast_mean": self._forecast.mean,
            "forecast_sigma": self._forecast.sigma,
            "forecast_rho": self._forecast.rho,
            "forecast_mask": self._forecast.mask,
            "time": float(self.sim.time),
            "step": self._steps,
            "forecaster": self.config.forecast.name,
        }
        frame: np.ndarray | None = self._renderer.render(scene)
        return frame

    def close(self) -> None:
        """Close the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def state(self) -> np.ndarray:
        """Global state: every robot's and human's position and velocity, flattened [m, m/s]."""
        robots, humans = self.sim.robots, self.sim.humans
        return np.concatenate(
            [robots.positions, robots.velocities, humans.positions, humans.velocities], axis=None
        ).astype(np.float32)

    # ------------------------------------------------------------------ helpers
    def _snapshot(self, i: int) -> CrowdState:
        robot = self.config.robot
        return CrowdState.of_robot(
            self.sim.agent_arrays(),
            i,
            robot.radius,
            robot.preferred_speed,
            self._headings[i],
            self.sim.wall_segments,
        )

    def _compute_forecast(self) -> HumanForecast:
        forecast = self._raw_forecast()
        check_forecast(forecast, step=self._steps, forecaster=self.config.forecast.name)
        return forecast

    def _raw_forecast(self) -> HumanForecast:
        name = self.config.forecast.name
        present = np.asarray(self.sim.humans.present, dtype=bool)
        if name == "none":
            return HumanForecast.empty(present.shape[0])
        if name == "oracle":
            return oracle_forecast(np.asarray(self.sim.lookahead(PRED_FRAMES)), present)
        positions, history_present = self.sim.history.last(8)
        history, mask = fill_history(
            np.asarray(positions),
            np.asarray(history_present, bool),
            self.config.forecast.history_fill,
        )
        samples = self.config.forecast.num_samples
        assert self._forecaster is not None
        return predict_batch(
            self._forecaster,
            [history],
            [mask],
            num_samples=samples,
            rngs=[self._np_random] if samples else None,
        )[0]

    def _observe(self, i: int) -> Observation:
        observation = self._observation_type.observe(self._states[i], self._forecast)
        others = np.zeros((max(self.num_robots - 1, 1), 5), dtype=np.float32)
        live = set(self.agents)
        row = 0
        for j in range(self.num_robots):
            if j == i:
                continue
            if self.possible_agents[j] in live:
                other = self._states[j]
                others[row, 0:2] = other.robot_position - self._states[i].robot_position
                others[row, 2:4] = other.robot_velocity
                others[row, 4] = other.robot_radius
            row += 1
        observation["robots"] = np.clip(others.reshape(-1), self._robot_low, self._robot_high)
        check_observation(observation, step=self._steps, agent=self.possible_agents[i])
        if self._flatten is not None:
            return self._flatten(observation)  # type: ignore[return-value]
        return observation
