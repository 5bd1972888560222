"""ORCA pedestrians: CrowdNav's and CrowdNav++'s human policy, on RVO2 through ``pyrvo``.

Optimal Reciprocal Collision Avoidance (van den Berg et al., 2011) picks for every agent the
velocity closest to its preferred one (towards its goal at ``v_pref``) that stays collision-free
for ``time_horizon`` s against every neighbour, each agent taking half of the avoidance. The
velocities it computes are the behaviour's target velocities: the world turns them into pymunk
forces, so bodies still collide, push and report contacts through pymunk.

How it maps onto the simulator:

- **Stateless RVO2.** Each force update clears the RVO2 agents and adds them again from the world's
  positions and velocities, then runs one RVO2 step of ``horizon`` s. Nothing of the C state
  carries over between updates, so ``CrowdSimulation.lookahead`` (which saves and restores the
  behaviour's Python state) and copies of a simulation stay exact. This is also what CrowdNav does:
  its ORCA policy overwrites every agent's position and velocity before each step.
- **One joint simulation.** RVO2 computes all new velocities from the current ones, so one
  simulator with every pedestrian gives each of them the same velocity as CrowdNav's one
  simulator per pedestrian, at a fraction of the cost.
- **The robot.** By default pedestrians see it: it is an RVO2 agent whose preferred velocity is its
  current velocity (its computed velocity is discarded; RVO2 still assumes it takes half of the
  avoidance, as in CrowdNav and CrowdNav++). With ``CrowdConfig.robot_visible = False`` it is not
  added and pedestrians walk into it (CrowdNav's invisible robot).
- **Walls and obstacles** are RVO2 obstacles: each wall segment becomes a rectangle as thick as
  the pymunk wall, each obstacle polygon is added counter-clockwise.
- **Goals** as for social force (:class:`~crowdnav_geo.crowd.behavior.GoalSeekingBehavior`),
  plus CrowdNav++'s optional random goal changes.

``pyrvo`` is the ``orca`` extra, not a core dependency: its wheels cover only CPython 3.11-3.13 on
x86_64 Linux, macOS and Windows (no aarch64 Linux, no 3.14), while the project supports every
Python >= 3.11. :func:`require_pyrvo` names the extra when it is missing.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from crowdnav_geo.crowd.behavior import AgentState, GoalSeekingBehavior, register_behavior
from crowdnav_geo.crowd.config import CrowdConfig
from crowdnav_geo.errors import MissingDependencyError
from crowdnav_geo.sim.world import WALL_THICKNESS_M

if TYPE_CHECKING:
    from crowdnav_geo.crowd.layout import ScenarioLayout
    from crowdnav_geo.crowd.scenarios import Scenario

#: [m] added to every planning radius, as CrowdNav does, so that touching is never "safe"
RADIUS_MARGIN_M = 0.01
_TIME_EPS_S = 1e-9


def require_pyrvo() -> ModuleType:
    """The ``pyrvo`` module (RVO2 bindings).

    Raises:
        MissingDependencyError: ``pyrvo`` is not installed (an ``ImportError``); the message names
            the extra that installs it.
    """
    try:
        import pyrvo
    except ImportError as error:
        raise MissingDependencyError(
            'the "orca" crowd behaviour needs the pyrvo package: pip install "crowdnav-geo[orca]" '
            "(wheels exist for CPython 3.11-3.13 on x86_64 Linux, macOS and Windows)"
        ) from error
    return pyrvo


def wall_rectangles(segments: np.ndarray, half_width: float = WALL_THICKNESS_M) -> np.ndarray:
    """Counter-clockwise rectangles ``[S, 4, 2]`` m around wall segments ``[S, 2, 2]`` m.

    Each rectangle holds the pymunk wall, a capsule of radius ``half_width``: it is ``2
    half_width`` wide and reaches ``half_width`` past both ends.
    """
    segments = np.asarray(segments, np.float64).reshape(-1, 2, 2)
    along = segments[:, 1] - segments[:, 0]
    unit = along / np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-12)
    start = segments[:, 0] - unit * half_width
    end = segments[:, 1] + unit * half_width
    normal = np.column_stack([-unit[:, 1], unit[:, 0]]) * half_width
    return np.stack([start - normal, end - normal, end + normal, start + normal], axis=1)


def counter_clockwise(polygon: np.ndarray) -> np.ndarray:
    """``polygon [K, 2]`` m with its vertices in counter-clockwise order (RVO2's convention)."""
    polygon = np.asarray(polygon, np.float64).reshape(-1, 2)
    x, y = polygon[:, 0], polygon[:, 1]
    signed_area = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    return polygon if signed_area >= 0.0 else polygon[::-1]


@register_behavior
class OrcaBehavior(GoalSeekingBehavior):
    """Pedestrians avoid each other, the robot and the walls with ORCA (see the module doc).

    Args:
        config: The crowd configuration; ORCA's constants are ``config.orca``.

    Raises:
        MissingDependencyError: ``pyrvo`` is not installed.
    """

    name = "orca"
    mutable_state: ClassVar[tuple[str, ...]] = (
        *GoalSeekingBehavior.mutable_state,
        "_change_index",
    )

    def __init__(self, config: CrowdConfig) -> None:
        super().__init__(config)
        self._pyrvo = require_pyrvo()

    def reset(self, scenario: Scenario, layout: ScenarioLayout, rng: np.random.Generator) -> None:
        """Take goals from ``layout``, draw preferred speeds and build the RVO2 obstacles."""
        super().reset(scenario, layout, rng)
        cfg, orca = self.config, self.config.orca
        self.num_robots = len(layout.robot_starts)
        self._change_index = 0
        self._time_step = 0.0
        self._sim: Any = None
        self._obstacles = [wall_rectangles(layout.walls)[i] for i in range(len(layout.walls))]
        self._obstacles += [counter_clockwise(p) for p in layout.obstacles]
        self._params = (
            orca.neighbor_dist,
            orca.max_neighbors,
            orca.time_horizon,
            orca.time_horizon_obst,
        )
        self._human_radius = cfg.human_radius + RADIUS_MARGIN_M + orca.safety_space
        self._robot_radius = cfg.robot_radius + RADIUS_MARGIN_M + orca.safety_space

    def sample_speeds(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """Preferred speeds ``[count]`` m/s: ``v_pref``, or U(v_pref -+ v_pref_spread)."""
        orca = self.config.orca
        if orca.v_pref_spread == 0.0:
            return np.full(count, orca.v_pref)
        low, high = orca.v_pref - orca.v_pref_spread, orca.v_pref + orca.v_pref_spread
        return rng.uniform(low, high, count)

    def update(self, state: AgentState, rng: np.random.Generator) -> None:
        """Arrivals as for social force, then CrowdNav++'s random goal changes if enabled."""
        super().update(state, rng)
        orca = self.config.orca
        if not orca.random_goal_changes:
            return
        index = math.floor(state.time / orca.goal_change_period + _TIME_EPS_S)
        if index <= self._change_index:
            return
        self._change_index = index
        walking = self._present & ~self._passing  # not on their way out or away
        changing = np.flatnonzero((rng.random(self.num_humans) < orca.goal_change_chance) & walking)
        if len(changing):
            positions, _ = state.humans
            self._new_goals(changing, positions, rng, self.scenario.random_goals)
            self._origins[changing] = positions[changing]  # a new crossing starts here

    def _simulator(self, horizon: float, num_robots: int) -> Any:
        """The episode's RVO2 simulator: obstacles, then one agent per pedestrian and robot.

        Built once per episode (and again if ``horizon`` changes). Its agents are reused: RVO2
        keeps pointers to them in its k-d tree, so they are never removed, only overwritten.
        """
        if self._sim is None or self._time_step != horizon:
            orca = self.config.orca
            sim = self._pyrvo.RVOSimulator(
                horizon, *self._params, self._human_radius, orca.v_pref + orca.v_pref_spread
            )
            for polygon in self._obstacles:
                sim.add_obstacle([tuple(v) for v in polygon.tolist()])
            if self._obstacles:
                sim.process_obstacles()
            for i in range(self.num_humans):
                sim.add_agent(
                    (0.0, 0.0), *self._params, self._human_radius, self.preferred_speeds[i],
                    (0.0, 0.0),
                )  # fmt: skip
            for _ in range(num_robots if self.config.robot_visible else 0):
                sim.add_agent((0.0, 0.0), *self._params, self._robot_radius, 0.0, (0.0, 0.0))
            self._sim, self._time_step = sim, horizon
        return self._sim

    def target_velocities(self, state: AgentState, horizon: float) -> np.ndarray:
        """ORCA velocity ``complex [H]`` m/s of every pedestrian for the next ``horizon`` s.

        Every RVO2 agent's position, velocity and preferred velocity is overwritten from
        ``state`` first, so the result depends on ``state`` and the goals only.
        """
        r = state.num_robots
        sim = self._simulator(horizon, r)
        positions, velocities = state.humans
        to_target = self._targets(positions) - positions
        distance = np.abs(to_target)
        # CrowdNav's preferred velocity: towards the goal, no faster than reaching it in 1 s
        speeds = np.minimum(self._speeds(positions), distance)
        preferred = to_target * (speeds / np.maximum(distance, 1e-9))
        # one loop over plain floats (tolist): per-element numpy access costs more than RVO2
        set_position, set_velocity = sim.set_agent_position, sim.set_agent_velocity
        set_preferred = sim.set_agent_pref_velocity
        rows = zip(
            positions.real.tolist(),
            positions.imag.tolist(),
            velocities.real.tolist(),
            velocities.imag.tolist(),
            preferred.real.tolist(),
            preferred.imag.tolist(),
            strict=True,
        )
        for i, (px, py, vx, vy, ux, uy) in enumerate(rows):
            set_position(i, (px, py))
            set_velocity(i, (vx, vy))
            set_preferred(i, (ux, uy))
        if self.config.robot_visible:
            for j in range(r):
                # a robot keeps its current velocity as far as the pedestrians can tell
                p, v, agent = state.positions[j], state.velocities[j], self.num_humans + j
                sim.set_agent_position(agent, (p.real, p.imag))
                sim.set_agent_velocity(agent, (v.real, v.imag))
                sim.set_agent_pref_velocity(agent, (v.real, v.imag))
                sim.set_agent_max_speed(agent, abs(v))
        sim.do_step()
        chosen = map(sim.get_agent_velocity, range(self.num_humans))
        return np.array([complex(w.x, w.y) for w in chosen], dtype=np.complex128)

    def __getstate__(self) -> dict[str, Any]:
        """Pickle/deepcopy without the RVO2 simulator (C state) and the module; both are rebuilt."""
        state = self.__dict__.copy()
        state["_sim"] = None
        state.pop("_pyrvo", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._pyrvo = require_pyrvo()
