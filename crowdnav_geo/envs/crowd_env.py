"""``CrowdGeo-v0``: a robot crossing a pymunk crowd, with forecasts in the observation."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from crowdnav_geo.config import config_to_dict
from crowdnav_geo.envs.action import ResidualAction, make_action_type
from crowdnav_geo.envs.config import (
    OBS_FRAMES,
    PRED_FRAMES,
    EnvConfig,
    crowd_config,
    make_env_config,
    update_env_config,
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
from crowdnav_geo.envs.reward import reward_terms, reward_weights, total_reward
from crowdnav_geo.envs.state import CrowdState
from crowdnav_geo.errors import ConfigError, SimulationError

#: Config sections whose change would change the spaces; they cannot change at reset.
SPACE_KEYS = ("observation", "action")
#: Keys ``reset(options=...)`` accepts.
RESET_OPTIONS = ("config",)
ROBOT_COLLISIONS = frozenset({"robot-human", "robot-wall"})


class CrowdGeoEnv(gym.Env[Observation, Any]):
    """A holonomic robot navigating to a goal through a simulated crowd whose futures it is told.

    ## Description
    One robot (a disc of radius 0.3 m, preferred speed 1 m/s) starts on one side of a scene and must
    reach its goal through pedestrians driven by the social-force model (or replayed from ETH/UCY).
    The pymunk world resolves contacts. Every 0.4 s (the forecaster frame period) a trajectory
    forecaster (the shipped GNN by default) predicts each pedestrian's next 12 frames (4.8 s) from
    the last 8 frames; the forecast is part of the observation and feeds the intrusion penalty.
    The default, ``CrowdGeo-v0``, is CrowdNav's circle crossing (radius 4 m) with 10 humans.

    ## Observation Space
    A flat ``Dict`` of ``Box``es (``observation.type = "crowd"``, see
    :class:`~crowdnav_geo.envs.observation.CrowdObservation`), every key 1-D as SB3 wants:
    ``robot`` [8], ``humans`` [K * 6], ``human_mask`` [K], ``forecasts`` [K * 12 * 5],
    ``forecast_mask`` [K] (``unflatten`` gives [K, 6] and [K, 12, 5] views), with K =
    ``observation.max_humans`` (10) nearest humans by clearance, nearest first, zero-padded.
    Positions are relative to the robot, in world axes. Forecasts come from the simulation's
    ring buffer of the last 8 frames (0.4 s apart). Every episode starts with a past: replay
    with the recording's frames before the start, simulated crowds after walking
    ``crowd.burn_in`` seconds (3.2 s by default, the robot absent). A pedestrian seen for fewer
    than 8 frames (it entered mid-episode) has the missing ones filled as ``forecast.history_fill``
    says (``extrapolate``: its first observed velocity backwards). Forecasters by name
    (``forecast.name``): ``gnn`` (shipped deploy weights), ``constant_velocity``, ``linear``,
    ``oracle`` (look-ahead copy of the simulation; the recording in replay) and ``none``.
    The corridor and doorway ids use ``crowd_walls``, which adds the nearest wall segments.

    ## Action Space
    ``holonomic`` (default): ``Box(-1, 1, (2,))``, the velocity over the preferred speed; clipped
    per component and then to the unit disc. ``unicycle``: ``Box(-1, 1, (2,))`` = (speed, turn).
    ``discrete``: ``Discrete(81)``, stop plus 5 speeds x 16 headings. A NaN/inf action raises
    :class:`~crowdnav_geo.envs.action.InvalidActionError`.

    ## Rewards
    ``sum(weight * term)`` over the terms success, collision, discomfort, progress, intrusion and
    time (see :class:`~crowdnav_geo.envs.config.RewardConfig`); the raw terms are in
    ``info["rewards"]``.

    ## Episode End
    Terminated on success (robot centre within ``goal_tolerance`` = 0.3 m of the goal) or on a
    pymunk contact of the robot with a human or a wall (collision wins if both happen in one step).
    Truncated at ``time_limit`` (25 s = 62 steps by default). Stepping again before ``reset`` raises
    ``gymnasium.error.ResetNeeded``.

    ## Info
    Every step: ``rewards`` (raw terms), ``is_success``, ``collision``, ``collision_kind``
    ("robot-human", "robot-wall", both comma-joined, or ""), ``timeout``, ``time`` [s],
    ``goal_distance`` [m], ``min_clearance`` [m], and running ``path_length``, ``min_separation``,
    ``discomfort_steps``, ``forecast_ade``, ``forecast_fde``, ``forecasts_scored``. At the end,
    ``episode_metrics`` (see :class:`~crowdnav_geo.envs.metrics.EpisodeMetrics.summary`).

    ## Arguments
    ``gym.make("CrowdGeo-v0", config={...}, render_mode=None | "human" | "rgb_array")``. ``config``
    is a nested dict of :class:`~crowdnav_geo.envs.config.EnvConfig` overrides (an unknown key
    raises :class:`~crowdnav_geo.errors.ConfigError` naming it); ``reset(options={"config":
    {...}})`` changes it for the following episodes (except the ``observation``/``action`` sections,
    which fix the spaces). ``preset`` picks the base config (the registered ids set it). ``config``
    may also be a complete :class:`~crowdnav_geo.envs.config.EnvConfig`, e.g. a scenario file's
    ``env_config_from_file("envs/doorway.toml")``, used as it is.
    ``warmup_time`` [s] lets the crowd walk (robot waiting) before the episode starts.

    ## Version History
    - v0: first release.
    """

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        config: Mapping[str, Any] | EnvConfig | None = None,
        render_mode: str | None = None,
        preset: str = "circle_crossing",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        self.config: EnvConfig = make_env_config(preset, config)
        self._observation_type = make_observation_type(self.config)
        self._action_type = make_action_type(self.config)
        self.observation_space = self._observation_type.space()
        self.action_space = self._action_type.space()
        self._base_planner: Any = None
        if isinstance(self._action_type, ResidualAction):
            self._base_planner = self._make_base_planner()
        self.sim: Any = None
        self._sim_key: Any = None
        self._build_sim()
        self._forecaster: Any = None
        self._load_forecaster()
        self._renderer: Any = None
        self._needs_reset = True
        self._state: CrowdState | None = None
        self._forecast: HumanForecast | None = None
        self._command = np.zeros((1, 2))  # [1, 2] m/s, rewritten every step

    # ------------------------------------------------------------------ building
    def _build_sim(self) -> None:
        from crowdnav_geo.crowd import CrowdSimulation

        config = crowd_config(self.config, num_robots=1)
        key = repr(config)
        if key == self._sim_key:
            return
        self.sim = CrowdSimulation(config)
        self._sim_key = key

    def _load_forecaster(self) -> None:
        name, checkpoint = self.config.forecast.name, self.config.forecast.checkpoint
        crowd = self.sim.config
        self._forecaster = (
            None
            if name in ENV_FORECASTERS
            else env_forecaster(name, checkpoint, crowd.scenario, crowd.behavior)
        )

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Start an episode; ``options={"config": {...}}`` overrides the config from now on.

        A reconfigure that fails (a bad key or value, or a scene that cannot be spawned) raises
        and leaves the previous config in force: the next plain ``reset()`` works as before.

        Raises:
            ConfigError: ``options`` is not a dict, has a key other than ``"config"``, or the
                new config is invalid.
            SimulationError: The episode cannot be spawned.
        """
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise ConfigError(f"options must be a dict, got {type(options).__name__}")
        unknown = sorted(set(options or {}) - set(RESET_OPTIONS))
        if unknown:
            raise ConfigError(
                f"reset options: unknown key {unknown[0]!r}; valid keys: {', '.join(RESET_OPTIONS)}"
            )
        if options and "config" in options:
            saved = (self.config, self.sim, self._sim_key, self._forecaster)
            try:
                self._reconfigure(options["config"])
                return self._start()
            except Exception:
                self.config, self.sim, self._sim_key, self._forecaster = saved
                self._needs_reset = True
                raise
        return self._start()

    def _start(self) -> tuple[Observation, dict[str, Any]]:
        self._begin_episode()
        self._apply_forecast(self._compute_forecast())
        return self._observe(), self._reset_info()

    def step(self, action: Any) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        """Advance one control step of ``config.dt`` seconds."""
        self._advance(action)
        if self._forecast_due:
            self._apply_forecast(self._compute_forecast())
        return self._finish_step()

    def render(self) -> np.ndarray | None:
        """Draw the scene: ``rgb_array`` returns ``uint8 [H, W, 3]``; ``human`` opens a window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to gym.make")
            return None
        if self._state is None:
            raise gym.error.ResetNeeded("Cannot call env.render() before calling env.reset()")
        if self._renderer is None:
            from crowdnav_geo.rendering import CrowdRenderer

            self._renderer = CrowdRenderer(self.render_mode, fps=self.metadata["render_fps"])
        frame: np.ndarray | None = self._renderer.render(self.render_scene())
        return frame

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ phases of a step
    def _reconfigure(self, overrides: Mapping[str, Any]) -> None:
        if not isinstance(overrides, Mapping):
            raise ConfigError("options['config'] must be a dict of EnvConfig overrides")
        for key in SPACE_KEYS:
            if key in overrides:
                raise ConfigError(
                    f"config.{key} fixes the {key} space and cannot change at reset; "
                    f"pass it to gym.make(..., config={{'{key}': ...}}) instead"
                )
        previous = self.config
        self.config = update_env_config(self.config, overrides)  # reset() rolls back on failure
        self._build_sim()
        new = (self.config.forecast.name, self.config.forecast.checkpoint)
        if new != (previous.forecast.name, previous.forecast.checkpoint):
            self._load_forecaster()

    def _make_base_planner(self) -> Any:
        """The residual action's planner; adds ``base_action`` to the observation space."""
        from gymnasium import spaces

        from crowdnav_geo.policies.planners import make_planner

        if not isinstance(self.observation_space, spaces.Dict):
            raise ConfigError("action.type 'residual' needs a Dict observation (e.g. 'crowd')")
        action = self.config.action
        planner = make_planner(action.base_planner, **action.base_planner_options)
        base = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Dict({**self.observation_space.spaces, "base_action": base})
        return planner

    def _begin_episode(self) -> None:
        if self._base_planner is not None:
            self._base_planner.reset()
        if self.config.scenario.startswith("replay"):
            # The number of replayed pedestrians changes between episodes; a fresh simulation
            # (about 2 ms; recordings are cached) keeps no per-pedestrian state from the last one.
            self._sim_key = None
            self._build_sim()
        self.sim.reset(self.np_random, num_robots=1)
        self._start_time = 0.0
        for _ in range(round(self.config.warmup_time / self.config.dt)):
            self.sim.step(np.zeros((1, 2)))  # the crowd walks, the robot waits; contacts ignored
        self._start_time = float(self.sim.time)
        self._steps = 0
        self._max_steps = self.config.max_steps
        self._reward_weights = reward_weights(self.config.reward)
        robot = self.sim.robots
        dx, dy = robot.goals[0] - robot.positions[0]
        self._heading = math.atan2(dy, dx)
        self._state = self._snapshot()
        self._previous_state: CrowdState = self._state
        self._metrics = EpisodeMetrics(self.config.reward.discomfort_distance, self.config.dt)
        self._collision = False
        self._collision_kind = ""
        self._success = False
        self._timeout = False
        self._needs_reset = False
        self._forecast_due = True
        self._frames_seen = self.sim.history.frames_appended
        self._none_forecast = HumanForecast.empty(self._state.num_humans)

    def _snapshot(self) -> CrowdState:
        sim, robot = self.sim, self.config.robot
        return CrowdState.of_robot(  # one robot: row 0, then the humans
            sim.agent_arrays(),
            0,
            robot.radius,
            robot.preferred_speed,
            self._heading,
            sim.wall_segments,
        )

    def _advance(self, action: Any) -> None:
        """Validate the action, step the world and decide the episode's end (no forecast yet)."""
        if self._needs_reset:
            raise gym.error.ResetNeeded(
                "Cannot call env.step(): the episode has ended (or never started); call env.reset()"
            )
        vx, vy, self._heading = self._action_type.velocity(action, self._heading)
        command = self._command  # the simulation reads it during the step (and a lookahead)
        command[0, 0] = vx
        command[0, 1] = vy
        try:
            collisions = self.sim.step(command)
        except SimulationError as error:
            self._needs_reset = True
            raise SimulationError(f"step {self._steps + 1}: {error}") from error
        self._steps += 1
        self._previous_state = self._state_or_fail()
        self._state = self._snapshot()
        kinds = (
            sorted({c.kind for c in collisions if c.kind in ROBOT_COLLISIONS and c.a == 0})
            if collisions
            else []
        )
        self._collision_kind = ",".join(kinds)
        self._collision = bool(kinds)
        self._success = not self._collision and (
            self._state.goal_distance <= self.config.goal_tolerance
        )
        self._timeout = not (self._collision or self._success) and self._steps >= self._max_steps
        # a forecast is due on the step during which a history frame (0.4 s apart) was recorded;
        # its true positions are the frame's, not the step's (they differ when dt = 0.25 s)
        frames = self.sim.history.frames_appended
        self._forecast_due = frames != self._frames_seen
        self._frames_seen = frames
        if self._forecast_due and not self._metrics.needs_frames:
            self._metrics.skip_frame()  # no forecast to score (always with ``none``)
        elif self._forecast_due:
            positions, present = self.sim.history.last(1)
            self._metrics.record_frame(np.asarray(positions[0]), np.asarray(present[0]))

    def forecast_request(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The filled history [8, H, 2] and mask [H] a library forecaster needs now, else None."""
        if self._forecaster is None:
            return None
        positions, present = self.sim.history.last(8)
        return fill_history(
            np.asarray(positions),
            np.asarray(present, dtype=bool),
            self.config.forecast.history_fill,
        )

    def _compute_forecast(self) -> HumanForecast:
        name = self.config.forecast.name
        if name == "none":
            return self._none_forecast
        if name == "oracle":
            future = np.asarray(self.sim.lookahead(PRED_FRAMES))
            return oracle_forecast(future, self._state_or_fail().human_present)
        request = self.forecast_request()
        assert request is not None
        return self.predict_forecasts([self], [request])[0]

    @staticmethod
    def predict_forecasts(
        envs: list[CrowdGeoEnv], requests: list[tuple[np.ndarray, np.ndarray]]
    ) -> list[HumanForecast]:
        """Forecast several environments (same forecaster) in one forward pass."""
        first = envs[0]
        samples = first.config.forecast.num_samples
        return predict_batch(
            first._forecaster,
            [r[0] for r in requests],
            [r[1] for r in requests],
            num_samples=samples,
            rngs=[env.np_random for env in envs] if samples else None,
        )

    def _apply_forecast(self, forecast: HumanForecast) -> None:
        if forecast is self._none_forecast:  # all zeros and masked: nothing to check or score
            self._forecast = forecast
            return
        check_forecast(forecast, step=self._steps, forecaster=self.config.forecast.name)
        self._forecast = forecast
        seen = frames_seen(self.sim.history.last(OBS_FRAMES)[1])
        self._metrics.record_forecast(forecast, seen)

    def _state_or_fail(self) -> CrowdState:
        if self._state is None:
            raise gym.error.ResetNeeded("call env.reset() first")
        return self._state

    def _finish_step(self) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        state, forecast = self._state_or_fail(), self._forecast
        assert forecast is not None
        terms = reward_terms(
            state,
            self._previous_state.goal_distance,
            forecast,
            success=self._success,
            collision=self._collision,
            dt=self.config.dt,
            config=self.config.reward,
        )
        self._metrics.record_step(self._previous_state, state, terms["intrusion"] < 0.0)
        reward = total_reward(terms, self._reward_weights)
        terminated = self._collision or self._success
        truncated = self._timeout
        info = self._step_info(terms)
        if terminated or truncated:
            self._needs_reset = True
            outcome = "collision" if self._collision else "success" if self._success else "timeout"
            info["episode_metrics"] = self._metrics.summary(outcome, self.episode_time)
        if self.render_mode == "human":
            self.render()
        return self._observe(), reward, terminated, truncated, info

    def _observe(self) -> Observation:
        assert self._forecast is not None
        observation = self._observation_type.observe(self._state_or_fail(), self._forecast)
        check_observation(observation, step=self._steps, agent="the robot")
        if self._base_planner is not None:  # the planner acts once per step, on what it sees now
            base = np.asarray(self._base_planner.act(observation), np.float32)
            assert isinstance(self._action_type, ResidualAction)
            self._action_type.base = base.astype(np.float64)
            observation = {**observation, "base_action": base}
        return observation

    def _step_info(self, terms: dict[str, float]) -> dict[str, Any]:
        state = self._state_or_fail()
        return {
            "rewards": terms,
            "is_success": self._success,
            "collision": self._collision,
            "collision_kind": self._collision_kind,
            "timeout": self._timeout,
            "time": self.episode_time,
            "goal_distance": state.goal_distance,
            "min_clearance": state.min_clearance,
            **self._metrics.step_info(),
        }

    def _reset_info(self) -> dict[str, Any]:
        state = self._state_or_fail()
        return {
            "time": self.episode_time,
            "goal_distance": state.goal_distance,
            "min_clearance": state.min_clearance,
            "config": config_to_dict(self.config),
        }

    # ------------------------------------------------------------------ views
    @property
    def episode_time(self) -> float:
        """Time since the episode started [s] (after any ``warmup_time``)."""
        return float(self.sim.time) - self._start_time

    @property
    def forecast(self) -> HumanForecast | None:
        """The latest forecast of every human slot (absolute positions)."""
        return self._forecast

    @property
    def state(self) -> CrowdState | None:
        """The latest snapshot of the robot and the crowd."""
        return self._state

    def render_scene(self) -> dict[str, Any]:
        """Everything the renderer draws, as plain arrays (world coordinates, metres)."""
        state = self._state_or_fail()
        trail_positions, trail_present = self.sim.history.last(self.config.trail_frames)
        forecast = self._forecast
        return {
            "walls": self.sim.walls,
            "humans": state.human_positions,
            "human_radii": state.human_radii,
            "human_present": state.human_present,
            "trails": np.asarray(trail_positions),
            "trail_present": np.asarray(trail_present, dtype=bool),
            "robot": state.robot_position,
            "robot_radius": state.robot_radius,
            "heading": state.heading,
            "goal": state.goal,
            "goal_tolerance": self.config.goal_tolerance,
            "forecast_mean": None if forecast is None else forecast.mean,
            "forecast_sigma": None if forecast is None else forecast.sigma,
            "forecast_rho": None if forecast is None else forecast.rho,
            "forecast_mask": None if forecast is None else forecast.mask,
            "time": self.episode_time,
            "step": self._steps,
            "forecaster": self.config.forecast.name,
            "collision": self._collision,
            "success": self._success,
        }
