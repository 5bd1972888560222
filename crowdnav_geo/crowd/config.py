"""Typed configuration of a simulated crowd. Every field states its unit."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Literal

from crowdnav_geo.errors import ConfigError


def _check_positive(owner: object, names: tuple[str, ...], *, allow_zero: bool = False) -> None:
    for name in names:
        value = getattr(owner, name)
        ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
        if not ok:
            bound = ">= 0" if allow_zero else "> 0"
            raise ConfigError(f"{type(owner).__name__}.{name} must be {bound}, got {value!r}")


@dataclass
class SocialForceConfig:
    """Constants of the Helbing & Molnár (1995) social-force model, with anticipation.

    Defaults are the values of D. Helbing and P. Molnár, "Social force model for pedestrian
    dynamics", Phys. Rev. E 51, 4282 (1995), unless stated otherwise. Two terms are added so that
    crowds move like the ETH/UCY recordings (docs/results/crowd_realism.md measured both):

    - an anticipatory force from the time to collision ``tau`` of each pair, the gradient in
      velocity of ``E = k tau^-2 exp(-tau / tau0)`` (I. Karamouzas, B. Skinner and S. J. Guy,
      "Universal power law governing pedestrian interactions", Phys. Rev. Lett. 113, 238701
      (2014): ``k = 1.5 m^2/s^2``, ``tau0 = 3 s``): people start to sidestep a few seconds before
      they would meet, instead of swerving when the short-range HM95 potential bites;
    - a turn-rate limit on the velocity's direction (ours): at most ``max_turn_rate`` of heading
      change per second; speed changes (braking) stay free.

    With anticipation the HM95 potential only keeps bodies apart, so its strength is lowered
    from HM95's 2.1 to 0.8 m^2/s^2 (ours; the measured choice between fewer contacts and less
    turning). ``anticipation_strength = 0``, ``max_turn_rate = 0`` and ``pedestrian_strength =
    2.1`` give back the plain HM95 model.
    """

    relaxation_time: float = 0.5  # [s] tau, time to reach the desired velocity (HM95)
    desired_speed_mean: float = 1.34  # [m/s] mean of the Gaussian desired speeds (HM95)
    desired_speed_std: float = 0.26  # [m/s] standard deviation of the desired speeds (HM95)
    desired_speed_min: float = 0.5  # [m/s] lower clip of sampled desired speeds (ours)
    max_speed_factor: float = 1.3  # v_max = 1.3 v0 (HM95)
    pedestrian_strength: float = 0.8  # [m^2/s^2] V0 of the pedestrian potential (HM95: 2.1)
    pedestrian_range: float = 0.3  # [m] sigma of the pedestrian potential (HM95)
    # [s] Delta t of the other's step in the elliptical potential. HM95 suggest ~2 s; we use the
    # 0.4 s of the reference implementations (Kreiss's socialforce, PySocialForce): with 2 s people
    # dodge the 2.6 m "path ahead" of everyone, and docs/results/crowd_realism.md measured more
    # contacts and more turning with it.
    step_time: float = 0.4
    wall_strength: float = 10.0  # [m^2/s^2] U0 of the wall potential (HM95)
    wall_range: float = 0.2  # [m] R of the wall potential (HM95)
    field_of_view: float = 200.0  # [deg] 2 phi, the angle of full sensitivity (HM95)
    out_of_view_factor: float = 0.5  # c, weight of forces from behind (HM95)
    robot_strength_factor: float = 1.0  # factor on V0 for a visible robot (ours; 1: a person)
    use_body_radii: bool = (
        True  # agent potentials on gaps between body surfaces (ours; HM95: points)
    )
    interaction_cutoff: float = (
        3.0  # [m] skip pairs farther than |s| + this (force < 5e-5 V0/sigma)
    )
    anticipation_strength: float = 1.5  # [m^2/s^2] k of the time-to-collision energy (KSG14)
    anticipation_time: float = 3.0  # [s] tau0, its exponential cutoff (KSG14)
    anticipation_horizon: float = 8.0  # [s] collisions further ahead than this are ignored (ours)
    anticipation_max: float = 5.0  # [m/s^2] cap on the summed anticipatory acceleration (ours)
    max_turn_rate: float = 60.0  # [deg/s] heading change of a walker per second; 0: no limit (ours)
    backend: Literal["auto", "numpy", "numba"] = "auto"  # "auto": numba when installed

    def __post_init__(self) -> None:
        _check_positive(
            self,
            (
                "relaxation_time",
                "desired_speed_mean",
                "desired_speed_min",
                "max_speed_factor",
                "pedestrian_range",
                "step_time",
                "wall_range",
                "field_of_view",
                "interaction_cutoff",
            ),
        )
        _check_positive(
            self,
            (
                "desired_speed_std",
                "pedestrian_strength",
                "wall_strength",
                "out_of_view_factor",
                "robot_strength_factor",
                "anticipation_strength",
                "anticipation_max",
                "max_turn_rate",
            ),
            allow_zero=True,
        )
        _check_positive(self, ("anticipation_time", "anticipation_horizon"))
        if self.field_of_view > 360.0:
            raise ConfigError(
                f"SocialForceConfig.field_of_view must be <= 360, got {self.field_of_view}"
            )


@dataclass
class OrcaConfig:
    """Constants of ORCA pedestrians (behaviour ``"orca"``, RVO2 through the ``pyrvo`` package).

    Defaults are CrowdNav's human policy: vita-epfl/CrowdNav ``crowd_sim/envs/policy/orca.py``
    (commit ba7d954) sets neighbour distance 10 m, 10 neighbours, time horizons 5 s and 5 s,
    radius 0.3 m, maximum speed 1 m/s and safety space 0, and ``crowd_nav/configs/env.config``
    (commit b8d7979) gives humans ``v_pref = 1`` and ``randomize_attributes = false``. The planning
    radius is the body radius ``CrowdConfig.human_radius`` (0.3 m by default) plus 0.01 m plus
    ``safety_space``, as in CrowdNav. CrowdNav++ (Shuijing725/CrowdNav_Prediction_AttnGraph,
    ``crowd_nav/configs/config.py``, commit c24d1ed) uses ``safety_space = 0.15``,
    ``random_goal_changing = True`` with ``goal_change_chance = 0.5``, checked whenever the
    episode time is a multiple of 5 s (``crowd_sim/envs/crowd_sim.py``, commit 9a860be), and
    ``randomize_attributes = True``, which draws ``v_pref`` from U(0.5, 1.5) m/s
    (``crowd_sim/envs/utils/agent.py``): ``v_pref_spread = 0.5`` here.
    """

    neighbor_dist: float = 10.0  # [m] centre distance within which others are considered
    max_neighbors: int = 10  # at most this many nearest others are considered
    time_horizon: float = 5.0  # [s] velocities are collision-free this long against agents
    time_horizon_obst: float = 5.0  # [s] ... and this long against walls and obstacles
    v_pref: float = 1.0  # [m/s] preferred (and maximum) walking speed
    v_pref_spread: float = 0.0  # [m/s] v_pref drawn from U(v_pref -+ this) (CrowdNav++: 0.5)
    safety_space: float = 0.0  # [m] added to every planning radius (CrowdNav++: 0.15)
    random_goal_changes: bool = False  # change goals mid-walk at random (CrowdNav++: True)
    goal_change_chance: float = 0.5  # probability per pedestrian at each change time
    goal_change_period: float = 5.0  # [s] change times are the multiples of this

    def __post_init__(self) -> None:
        _check_positive(
            self, ("neighbor_dist", "time_horizon", "time_horizon_obst", "goal_change_period")
        )
        _check_positive(self, ("v_pref_spread", "safety_space"), allow_zero=True)
        if self.max_neighbors < 1:
            raise ConfigError(f"OrcaConfig.max_neighbors must be >= 1, got {self.max_neighbors}")
        if not 0.0 < self.v_pref - self.v_pref_spread <= self.v_pref:
            raise ConfigError(
                f"OrcaConfig: v_pref - v_pref_spread must be > 0 m/s, got v_pref={self.v_pref} "
                f"and v_pref_spread={self.v_pref_spread}"
            )
        if not 0.0 <= self.goal_change_chance <= 1.0:
            raise ConfigError(
                f"OrcaConfig.goal_change_chance must be in [0, 1], got {self.goal_change_chance}"
            )


@dataclass
class LayoutConfig:
    """Sizes of the built-in scenarios."""

    circle_radius: float = 4.0  # [m] circle crossing (CrowdNav's 4 m)
    square_width: float = 10.0  # [m] square crossing (CrowdNav's 10 m)
    corridor_length: float = 16.0  # [m] bidirectional corridor
    corridor_width: float = 4.0  # [m]
    room_length: float = 12.0  # [m] doorway: two rooms side by side, this long in total
    room_width: float = 8.0  # [m]
    door_width: float = 1.6  # [m] gap between the rooms: two 0.6 m wide people can pass
    spawn_noise: float = 0.5  # [m] half-width of the uniform noise on circle-crossing spawns
    # [m] walkers leave this far beyond an open scene's edge (circle, square, corridor ends) and
    # come back in as far out (CrowdConfig.reenter)
    exit_margin: float = 1.5

    def __post_init__(self) -> None:
        _check_positive(self, tuple(f.name for f in fields(self) if f.name != "spawn_noise"))
        _check_positive(self, ("spawn_noise",), allow_zero=True)


@dataclass
class ReplayConfig:
    """Dataset replay of an ETH/UCY recording (scenarios ``replay_<scene>``)."""

    data_root: str | None = None  # folder with all_data/ (default: $CROWDGEO_DATA, then the cache)
    start_time: float | None = None  # [s] recording time of the episode start (None: random)
    window: float = 60.0  # [s] pedestrians entering within this long after the start are simulated
    reactive: bool = False  # switch to social force near a robot, then rejoin the recorded path
    reactive_radius: float = 1.5  # [m] robot distance that switches a pedestrian to social force
    rejoin_radius: float = 2.0  # [m] robot distance beyond which it heads back to its path
    rejoin_lead: float = 1.2  # [s] it steers at its recorded position this far in the future
    rejoin_tolerance: float = 0.15  # [m] within this of the recorded position it replays again

    def __post_init__(self) -> None:
        _check_positive(self, ("window", "reactive_radius", "rejoin_lead", "rejoin_tolerance"))
        if self.rejoin_radius < self.reactive_radius:
            raise ConfigError(
                f"ReplayConfig.rejoin_radius ({self.rejoin_radius}) must be >= reactive_radius "
                f"({self.reactive_radius})"
            )


@dataclass
class CrowdConfig:
    """A crowd, its robots and the world they share.

    The control step ``dt`` is split into ``physics_substeps`` equal pymunk sub-steps; the social
    force is evaluated and re-applied on every sub-step.
    """

    scenario: str = "circle_crossing"  # a name from available_scenarios()
    # how simulated pedestrians move: a behaviour name ("social_force", "orca"); replay
    # scenarios replay their recording instead
    behavior: str = "social_force"
    num_humans: int = 5  # pedestrians (replay scenarios take theirs from the recording)
    num_robots: int = 1  # robots (reset(num_robots=...) overrides it)
    dt: float = 0.4  # [s] control step (the forecaster's frame period by default)
    physics_substeps: int = 4  # pymunk sub-steps per control step (0.1 s each by default)
    force_updates: int = 4  # behaviour (social-force) evaluations per control step (every sub-step)
    frame_period: float = 0.4  # [s] period of the history frames handed to the forecaster
    history_frames: int = 20  # frames kept in the history ring buffer
    # [s] simulated scenes: the crowd walks at least this long, robots absent, before the episode
    # starts, so that forecasters see walked histories (3.2 s = 8 frame periods); 0 disables it.
    # Replay starts from the recording's past instead (see CrowdSimulation.reset).
    burn_in: float = 3.2
    human_radius: float = 0.3  # [m]
    robot_radius: float = 0.3  # [m]
    human_mass: float = 80.0  # [kg] (HM95's typical pedestrian)
    robot_mass: float = 80.0  # [kg]
    robot_visible: bool = True  # False: pedestrians ignore the robot (CrowdNav's invisible robot)
    goal_tolerance: float = 0.3  # [m] a pedestrian within this of its goal has arrived
    new_goal_on_arrival: bool = True  # an arrived pedestrian gets a new goal (else it stops)
    # with new goals: an arrived pedestrian walks on through its goal, leaves the scene and comes
    # back in as a new track (scenes with open edges); False, or a closed scene: it turns round
    reenter: bool = True
    spawn_clearance: float = 0.1  # [m] extra gap between spawned bodies and to walls
    social_force: SocialForceConfig = field(default_factory=SocialForceConfig)
    orca: OrcaConfig = field(default_factory=OrcaConfig)
    layout: LayoutConfig = field(default_factory=LayoutConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)

    def __post_init__(self) -> None:
        _check_positive(
            self,
            ("dt", "frame_period", "human_radius", "robot_radius", "human_mass", "robot_mass"),
        )
        _check_positive(self, ("goal_tolerance", "spawn_clearance"), allow_zero=True)
        for name in ("num_humans", "num_robots"):
            if getattr(self, name) < 0:
                raise ConfigError(f"CrowdConfig.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("physics_substeps", "force_updates", "history_frames"):
            if getattr(self, name) < 1:
                raise ConfigError(f"CrowdConfig.{name} must be >= 1, got {getattr(self, name)}")
        _check_positive(self, ("burn_in",), allow_zero=True)
        if self.behavior != "social_force":  # the default needs no registry look-up
            from crowdnav_geo.crowd.behavior import check_behavior_name

            check_behavior_name(self.behavior)

    @property
    def physics_dt(self) -> float:
        """Length of one pymunk sub-step [s]."""
        return self.dt / self.physics_substeps
