"""Typed configuration of :class:`~crowdnav_geo.envs.crowd_env.CrowdGeoEnv`.

Every field states its unit. Users override any of them with a plain nested dict, through
``gym.make(env_id, config={...})`` or ``env.reset(options={"config": {...}})``; an unknown key
raises :class:`~crowdnav_geo.errors.ConfigError` naming it (see
:func:`crowdnav_geo.config.apply_overrides`).

Example:
    >>> cfg = make_env_config("circle_crossing", {"num_humans": 5, "reward": {"success": 5.0}})
    >>> cfg.num_humans, cfg.reward.success
    (5, 5.0)
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from crowdnav_geo.config import apply_overrides, check_finite_fields, check_number, config_to_dict
from crowdnav_geo.errors import ConfigError

#: The forecaster's frame period: 12 future steps of 0.4 s = 4.8 s (ETH/UCY annotation rate).
FORECAST_FRAME_PERIOD_S = 0.4
#: Observed and predicted frames of every forecaster.
OBS_FRAMES = 8
PRED_FRAMES = 12
#: [m/s] largest ``robot.preferred_speed`` (the observation's bound on it).
MAX_PREFERRED_SPEED_MS = 10.0
#: [m] largest robot or human radius (the observation's bound on it).
MAX_RADIUS_M = 2.0
#: [s] longest ``warmup_time`` (walked at every reset).
MAX_WARMUP_S = 600.0


@dataclass
class RobotConfig:
    """The robot: a disc that follows the commanded velocity."""

    radius: float = 0.3  # [m]
    preferred_speed: float = 1.0  # [m/s] the action's full scale
    max_turn_rate: float = 1.5707963267948966  # [rad/s] unicycle actions only

    def __post_init__(self) -> None:
        check_finite_fields(self, "robot")
        check_number("robot.radius", self.radius, gt=0.0, le=MAX_RADIUS_M, unit="m")
        check_number(
            "robot.preferred_speed",
            self.preferred_speed,
            gt=0.0,
            le=MAX_PREFERRED_SPEED_MS,
            unit="m/s",
        )
        check_number("robot.max_turn_rate", self.max_turn_rate, gt=0.0, unit="rad/s")


@dataclass
class ObservationConfig:
    """Which observation type, and how many humans it shows."""

    type: str = "crowd"  # a name in crowdnav_geo.envs.observation.OBSERVATION_TYPES
    max_humans: int = 10  # K nearest humans shown, nearest first, zero-padded
    range: float = 20.0  # [m] relative positions are clipped to [-range, range]
    max_speed: float = 5.0  # [m/s] velocities are clipped to [-max_speed, max_speed]
    max_walls: int = 8  # crowd_walls only: nearest wall segments shown
    # [m] humans whose centre is farther than this from the robot's are not shown (None: all)
    sensor_range: float | None = None

    def __post_init__(self) -> None:
        if self.sensor_range is not None and self.sensor_range <= 0.0:
            raise ConfigError(f"observation.sensor_range must be > 0 m, got {self.sensor_range}")
        if self.max_walls < 1:
            raise ConfigError(f"observation.max_walls must be >= 1, got {self.max_walls}")
        if self.max_humans < 1:
            raise ConfigError(f"observation.max_humans must be >= 1, got {self.max_humans}")
        check_finite_fields(self, "observation")
        check_number("observation.range", self.range, gt=0.0, unit="m")
        check_number("observation.max_speed", self.max_speed, gt=0.0, unit="m/s")


@dataclass
class ActionConfig:
    """Which action type. ``holonomic`` is ``Box(-1, 1, (2,))`` = velocity / preferred speed.

    ``residual`` is holonomic too, but the action is a correction added to what the planner
    ``base_planner`` would do: ``base + residual_scale * action``, then clipped to the unit disc
    (residual policy learning). The env runs the planner on every observation and shows its action
    as the observation key ``base_action``. ``base_planner_options`` override fields of that
    planner's config (e.g. ``{"intrusion_weight": 20.0}`` for ``mpc``).
    """

    type: str = "holonomic"  # a name in crowdnav_geo.envs.action.ACTION_TYPES
    num_speeds: int = 5  # discrete only: speeds (exponentially spaced up to preferred speed)
    num_headings: int = 16  # discrete only: headings evenly spaced over the circle
    base_planner: str = "mpc"  # residual only: a name in crowdnav_geo.policies.planners.PLANNERS
    base_planner_options: dict[str, Any] = field(default_factory=dict)  # its config overrides
    residual_scale: float = 0.5  # residual only: action units per unit of correction

    def __post_init__(self) -> None:
        if self.num_speeds < 1 or self.num_headings < 1:
            raise ConfigError("action.num_speeds and action.num_headings must be >= 1")
        if not (math.isfinite(self.residual_scale) and 0.0 < self.residual_scale <= 2.0):
            raise ConfigError(
                f"action.residual_scale must be in (0, 2], got {self.residual_scale!r}"
            )


@dataclass
class RewardConfig:
    """Weights of the named reward terms; the reward is ``sum(weight * term)``.

    The raw terms, reported every step in ``info["rewards"]``, are:

    - ``success``: 1 on the step the goal is reached.
    - ``collision``: -1 on a collision with a human or a wall.
    - ``discomfort``: ``-(threshold - clearance) * dt`` when the clearance to the nearest human is
      under ``discomfort_distance`` [m s] (CrowdNav's discomfort penalty).
    - ``progress``: reduction of the distance to the goal during the step [m] (potential shaping).
    - ``intrusion``: ``-max_k 2^-(k+1)`` over humans and forecast steps k = 0..11 where the robot's
      position lies inside the human's disc at its predicted position (CrowdNav++'s prediction
      penalty); 0 without intrusion.
    - ``time``: -1 every step.

    The default weights are the ones PPO learned with (agents/ppo_circle5_gnn_attention: 85 %
    success after 200k steps); with CrowdNav++-like ones (collision 20, progress 2, time 0.01)
    PPO learned to stand still (0 % success, 95-100 % timeouts after 100k-200k steps).
    """

    success: float = 10.0
    collision: float = 5.0
    discomfort: float = 10.0
    progress: float = 4.0
    intrusion: float = 5.0
    time: float = 0.05
    discomfort_distance: float = 0.2  # [m] surface-to-surface clearance that counts as discomfort

    def __post_init__(self) -> None:
        check_finite_fields(self, "reward")  # every weight too: a NaN weight makes NaN rewards
        check_number("reward.discomfort_distance", self.discomfort_distance, ge=0.0, unit="m")


@dataclass
class ForecastConfig:
    """Which forecaster predicts the humans' next 12 frames (0.4 s apart)."""

    name: str = "gnn"  # "gnn", "constant_velocity", "linear", "oracle" or "none"
    num_samples: int = 0  # > 0: also score best-of-K ADE/FDE with K samples (GNN only)
    checkpoint: str | None = None  # gnn only: a weight file instead of the shipped deploy weights
    # frames before a pedestrian was first seen (it entered mid-episode): "extrapolate" its first
    # observed velocity backwards, "extrapolate_mean" its mean one, or "repeat" its first position
    # (a standing start); docs/results/history_fill.md compares them
    history_fill: Literal["extrapolate", "extrapolate_mean", "repeat"] = "extrapolate"

    def __post_init__(self) -> None:
        if self.num_samples < 0:
            raise ConfigError(f"forecast.num_samples must be >= 0, got {self.num_samples}")


@dataclass
class EnvConfig:
    """Everything that defines one CrowdGeo episode.

    ``crowd`` holds extra keys passed to :class:`crowdnav_geo.crowd.CrowdConfig` (for instance a
    recording for replay, or the social-force constants); they are checked against it when the
    environment is built, and an unknown key there is an error too.
    """

    scenario: str = "circle_crossing"  # a name in crowdnav_geo.crowd.available_scenarios()
    num_humans: int = 10
    dt: float = 0.4  # [s] control step
    time_limit: float = 25.0  # [s] then the episode is truncated
    goal_tolerance: float = 0.3  # [m] robot centre to goal distance that counts as success
    robot: RobotConfig = field(default_factory=RobotConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    forecast: ForecastConfig = field(default_factory=ForecastConfig)
    crowd: dict[str, Any] = field(default_factory=dict)
    trail_frames: int = 8  # rendering only: past positions drawn per pedestrian
    # [s] the crowd walks this long, the robot standing still, before the episode starts, so the
    # forecasters get real history (3.2 s = all 8 frames); 0 = CrowdNav's cold start
    warmup_time: float = 0.0

    def __post_init__(self) -> None:
        check_finite_fields(self)
        if self.num_humans < 0:
            raise ConfigError(f"num_humans must be >= 0, got {self.num_humans}")
        check_number("dt", self.dt, gt=0.0, unit="s")
        check_number("time_limit", self.time_limit, gt=0.0, unit="s")
        check_number("goal_tolerance", self.goal_tolerance, gt=0.0, unit="m")
        # every reset walks the crowd this long (a limit, so that a typo cannot hang a reset)
        check_number("warmup_time", self.warmup_time, ge=0.0, le=MAX_WARMUP_S, unit="s")
        if self.trail_frames < 1:
            raise ConfigError(f"trail_frames must be >= 1, got {self.trail_frames}")
        if self.robot.preferred_speed > self.observation.max_speed:
            raise ConfigError(
                f"robot.preferred_speed ({self.robot.preferred_speed} m/s) exceeds "
                f"observation.max_speed ({self.observation.max_speed} m/s), which would clip the "
                "robot's own speed in the observation; raise observation.max_speed"
            )
        check_crowd_keys(self)
        frames = self.warmup_time / FORECAST_FRAME_PERIOD_S
        if self.warmup_time < 0.0 or abs(frames - round(frames)) > 1e-6:
            raise ConfigError(
                f"warmup_time must be >= 0 s and a multiple of the forecaster frame period "
                f"{FORECAST_FRAME_PERIOD_S} s (so frames stay aligned), got {self.warmup_time}"
            )
        if self.dt > FORECAST_FRAME_PERIOD_S + 1e-9:
            raise ConfigError(
                f"dt = {self.dt} s must be at most the forecaster frame period "
                f"{FORECAST_FRAME_PERIOD_S} s (history frames are sampled every "
                f"{FORECAST_FRAME_PERIOD_S} s whatever the control step, e.g. 0.25 s)"
            )

    @property
    def steps_per_frame(self) -> int:
        """Control steps per forecaster frame, rounded (1 at the default 0.4 s; 2 at 0.25 s).

        Exact only when ``dt`` divides the frame period; the environments instead forecast on
        the step during which the simulation recorded a new history frame.
        """
        return round(FORECAST_FRAME_PERIOD_S / self.dt)

    @property
    def max_steps(self) -> int:
        """Control steps before the episode is truncated."""
        return max(1, round(self.time_limit / self.dt))


#: ``CrowdConfig`` keys the environment derives itself: key -> where they come from. Setting one
#: in ``config.crowd`` to a different value raises (one source of truth for each quantity).
DERIVED_CROWD_KEYS: dict[str, str] = {
    "scenario": "config.scenario",
    "num_humans": "config.num_humans",
    "dt": "config.dt",
    "robot_radius": "config.robot.radius",
    "frame_period": f"the forecaster's frame period ({FORECAST_FRAME_PERIOD_S} s)",
    "num_robots": "the environment (1 robot, or the parallel env's num_robots)",
}


def _derived_crowd_values(config: EnvConfig) -> dict[str, Any]:
    return {
        "scenario": config.scenario,
        "num_humans": config.num_humans,
        "dt": config.dt,
        "robot_radius": config.robot.radius,
        "frame_period": FORECAST_FRAME_PERIOD_S,
    }


def check_crowd_keys(config: EnvConfig) -> None:
    """Reject ``config.crowd`` keys that contradict what the environment derives.

    ``crowd.robot_radius``, ``crowd.dt``, ``crowd.num_humans``, ``crowd.scenario`` and
    ``crowd.frame_period`` may repeat the environment's own value (then they change nothing) but
    not differ from it; ``crowd.num_robots`` is always the environment's. ``crowd.history_frames``
    must hold the forecaster's 8 observed frames and the drawn trail.

    Raises:
        ConfigError: Naming the key, both values and the key to set instead.
    """
    crowd = config.crowd
    if not isinstance(crowd, Mapping):
        raise ConfigError(f"crowd: expected a dict of crowd overrides, got {type(crowd).__name__}")
    derived = _derived_crowd_values(config)
    for key, source in DERIVED_CROWD_KEYS.items():
        if key not in crowd:
            continue
        value = crowd[key]
        mine = derived.get(key)
        same = mine is not None and (
            value == mine
            or (
                isinstance(value, int | float)
                and isinstance(mine, int | float)
                and math.isclose(value, mine, rel_tol=1e-9, abs_tol=1e-12)
            )
        )
        if not same:
            raise ConfigError(
                f"config.crowd.{key} = {value!r} conflicts with {source}"
                + (f" = {mine!r}" if mine is not None else "")
                + f"; the environment sets it: leave crowd.{key} out"
                + (f" and set {source}" if source.startswith("config.") else "")
            )
    frames = crowd.get("history_frames")
    needed = max(OBS_FRAMES, config.trail_frames)
    if frames is not None and (not isinstance(frames, int) or frames < needed):
        raise ConfigError(
            f"config.crowd.history_frames must be an integer >= {needed} (the forecaster's "
            f"{OBS_FRAMES} observed frames and trail_frames = {config.trail_frames}), "
            f"got {frames!r}"
        )


def crowd_config(config: EnvConfig, num_robots: int = 1) -> Any:
    """The :class:`~crowdnav_geo.crowd.CrowdConfig` of an environment config.

    The environment's own quantities (see :data:`DERIVED_CROWD_KEYS`) come first, then the
    ``config.crowd`` overrides. Also bounds the robot's displacement per physics sub-step, since
    pymunk detects contacts only at the end of a sub-step: ``preferred_speed * physics_dt`` must
    not exceed :func:`~crowdnav_geo.sim.world.safe_substep_distance`, ``min(robot.radius +
    WALL_THICKNESS_M, (robot.radius + crowd.human_radius) / 2)`` (so the robot cannot cross a
    wall's centre line, nor close half a robot-human contact distance, between two contact checks;
    the half leaves the other half to the pedestrian). At the default 0.1 s sub-step that allows
    3 m/s; faster robots need more ``crowd.physics_substeps``.

    Raises:
        ConfigError: A bad crowd key, a radius beyond the observation's bound, or a speed that
            would tunnel (the message gives the sub-steps needed).
    """
    from crowdnav_geo.crowd import CrowdConfig
    from crowdnav_geo.sim.world import safe_substep_distance

    check_crowd_keys(config)
    overrides = {**_derived_crowd_values(config), "num_robots": num_robots}
    overrides.update({k: v for k, v in config.crowd.items() if k != "num_robots"})
    crowd = apply_overrides(CrowdConfig(), overrides, where="config.crowd")
    check_number("config.crowd.human_radius", crowd.human_radius, gt=0.0, le=MAX_RADIUS_M, unit="m")
    radius = config.robot.radius
    limit = safe_substep_distance(radius, crowd.human_radius)
    speed = config.robot.preferred_speed
    if speed * crowd.physics_dt > limit * (1 + 1e-9):
        needed = math.ceil(speed * crowd.dt / limit)
        needed = -(-needed // crowd.force_updates) * crowd.force_updates
        raise ConfigError(
            f"robot.preferred_speed = {speed} m/s moves the robot {speed * crowd.physics_dt:.3f} m "
            f"per physics sub-step ({crowd.physics_dt:.4g} s), more than the {limit:.3f} m that "
            "keeps pymunk from missing contacts (the robot would pass through walls and people); "
            f"set crowd.physics_substeps to {needed} or more, or lower the speed"
        )
    return crowd


#: Built-in presets (code, not files, so a wheel works without a checkout). Ids map to these.
PRESETS: dict[str, dict[str, Any]] = {
    "circle_crossing": {"scenario": "circle_crossing", "num_humans": 10},
    "corridor": {
        "scenario": "corridor",
        "num_humans": 10,
        "time_limit": 30.0,
        "observation": {"type": "crowd_walls"},
    },
    "doorway": {
        "scenario": "doorway",
        "num_humans": 8,
        "time_limit": 30.0,
        "observation": {"type": "crowd_walls"},
    },
    "replay": {"scenario": "replay_zara1", "time_limit": 30.0},
    "crowdnav": {  # CrowdGeo-CrowdNav-v0; sources and differences: crowdnav_geo.registration
        "scenario": "circle_crossing",
        "num_humans": 5,
        "dt": 0.25,
        "time_limit": 25.0,
        "observation": {"max_humans": 5},
        "crowd": {
            "behavior": "orca",
            "robot_visible": False,
            "burn_in": 0.0,
            "layout": {"circle_radius": 4.0},
        },
    },
    "crowdnav_pp": {  # CrowdGeo-CrowdNavPP-v0
        "scenario": "circle_crossing",
        "num_humans": 20,
        "dt": 0.25,
        "time_limit": 50.0,
        "observation": {"max_humans": 20, "sensor_range": 5.0},
        "crowd": {
            "behavior": "orca",
            "robot_visible": False,
            "burn_in": 0.0,
            "layout": {"circle_radius": 8.48528137423857},  # 6 sqrt(2) m
            "orca": {"safety_space": 0.15, "random_goal_changes": True, "v_pref_spread": 0.5},
        },
    },
}


def make_env_config(
    preset: str = "circle_crossing", overrides: Mapping[str, Any] | EnvConfig | None = None
) -> EnvConfig:
    """Build an :class:`EnvConfig` from a preset name and a dict of overrides.

    Args:
        preset: A key of :data:`PRESETS`.
        overrides: Nested dict of field -> value applied on top of the preset, or a complete
            :class:`EnvConfig` (e.g. from :func:`env_config_from_file`), which is used as it is
            (a checked copy; ``preset`` is then ignored).

    Raises:
        ConfigError: Unknown preset, unknown key, or an impossible value.
    """
    if isinstance(overrides, EnvConfig):
        return apply_overrides(EnvConfig(), config_to_dict(overrides))
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; valid presets: {', '.join(sorted(PRESETS))}")
    config = apply_overrides(EnvConfig(), PRESETS[preset])
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ConfigError(
            f"config: expected a dict of EnvConfig overrides, got {type(overrides).__name__}"
        )
    if overrides:
        config = apply_overrides(config, _merge_crowd(config, overrides))
    return config


def env_overrides(config: Mapping[str, Any] | EnvConfig | None) -> dict[str, Any]:
    """``config`` as a plain overrides dict: a copy of a dict, every field of an :class:`EnvConfig`.

    For code that passes a user's ``config`` on (to sub-processes, per-row copies): a complete
    config's dict overrides every field of any preset, so the result builds the same config.
    """
    if config is None:
        return {}
    if isinstance(config, EnvConfig):
        return config_to_dict(config)
    return dict(config)


def _merge_crowd(config: EnvConfig, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Merge a ``crowd`` override into the existing crowd dict instead of replacing it."""
    merged = dict(overrides)
    if isinstance(merged.get("crowd"), Mapping):
        merged["crowd"] = {**config.crowd, **merged["crowd"]}
    return merged


def update_env_config(config: EnvConfig, overrides: Mapping[str, Any] | None) -> EnvConfig:
    """Return ``config`` with ``overrides`` applied (``crowd`` keys are merged)."""
    if not overrides:
        return config
    return apply_overrides(config, _merge_crowd(config, overrides))


def load_env_config(path: str | Path) -> dict[str, Any]:
    """Read a scenario TOML file (see the top-level ``envs/`` folder) into an overrides dict.

    The file may name a ``preset`` at top level; the rest are :class:`EnvConfig` overrides.

    Raises:
        ConfigError: The file is missing or is not valid TOML (the message names file and line).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as error:
        raise ConfigError(f"{path}: scenario file not found") from error
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"{path}: not a text TOML file (byte {error.start} is not UTF-8)"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: invalid TOML: {error}") from error
    return data


def env_config_from_file(path: str | Path) -> EnvConfig:
    """Build an :class:`EnvConfig` from a scenario TOML file; keys are checked as for dicts.

    The file's ``preset`` (default ``circle_crossing``) is the base; its other keys override it.
    Pass the result as ``gym.make("CrowdGeo-Doorway-v0", config=env_config_from_file(path))``:
    a complete config is used as it is, whatever the id's preset.
    """
    data = load_env_config(path)
    preset = data.pop("preset", "circle_crossing")
    try:
        return make_env_config(str(preset), data)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from error
