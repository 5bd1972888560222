"""Scenario generators, seeded from the caller's ``np.random.Generator``, with a registry by name.

Adding a scenario means writing a :class:`Scenario` subclass decorated with
:func:`register_scenario`; :func:`make_scenario` then finds it by its ``name``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar, TypeVar

import numpy as np

from crowdnav_geo.crowd.config import CrowdConfig
from crowdnav_geo.crowd.layout import ScenarioLayout, place_without_overlap
from crowdnav_geo.errors import ConfigError

if TYPE_CHECKING:
    from crowdnav_geo.crowd.behavior import HumanBehavior


class Scenario(ABC):
    """Builds the walls, spawns and goals of an episode.

    Args:
        config: The crowd configuration (sizes are in ``config.layout``).
    """

    name: ClassVar[str] = ""

    def __init__(self, config: CrowdConfig) -> None:
        self.config = config

    @abstractmethod
    def generate(
        self, rng: np.random.Generator, num_humans: int, num_robots: int
    ) -> ScenarioLayout:
        """Return a fresh, validated layout drawn from ``rng``."""

    def new_goals(
        self, rng: np.random.Generator, positions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """Goals ``[k, 2]`` m for pedestrians at ``positions [k, 2]`` that reached ``goals [k, 2]``.

        The default sends them back to where they came from, mirrored through the origin.
        """
        return np.asarray(-goals)

    def steering_targets(self, positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Point each pedestrian walks towards now (complex ``[H]`` m); the default is its goal."""
        return goals

    def random_goals(
        self, rng: np.random.Generator, positions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """Goals ``[k, 2]`` m for pedestrians that change their mind mid-walk.

        The default hands out the goals of an arrival (:meth:`new_goals`).
        """
        return self.new_goals(rng, positions, goals)

    def entries(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Entry points and goals ``([count, 2], [count, 2])`` m of pedestrians coming back in.

        Scenes with open edges return points ``config.layout.exit_margin`` outside them; closed
        scenes return None, and their pedestrians turn towards a new goal instead of leaving.
        """
        return None

    def outside(self, positions: np.ndarray) -> np.ndarray:
        """``bool [k]``: points (complex ``[k]`` m) beyond the exit margin, where walkers leave."""
        return np.zeros(len(positions), dtype=bool)

    def exit_region(self) -> tuple[float, float, float] | None:
        """``(radius, half_x, half_y)`` [m] if :meth:`outside` is "beyond any of them", else None.

        A point is outside when its distance from the origin exceeds the radius, or ``|x|`` the
        half-width, or ``|y|`` the half-height (inf where unbounded). It lets compiled code test
        for exits; :func:`compiled_exit_region` uses it only where the same class defines both.
        """
        return None

    def make_behavior(self) -> HumanBehavior:
        """The pedestrian behaviour this scenario runs: ``config.behavior`` unless overridden."""
        from crowdnav_geo.crowd.behavior import make_behavior

        return make_behavior(self.config.behavior, self.config)

    def _place(
        self,
        rng: np.random.Generator,
        proposal: object,
        count: int,
        radius: float,
        layout: ScenarioLayout,
        occupied: np.ndarray | None = None,
        occupied_radius: float = 0.0,
        what: str = "human",
    ) -> np.ndarray:
        return place_without_overlap(
            rng,
            proposal,  # type: ignore[arg-type]
            count,
            radius,
            layout,
            occupied=occupied,
            occupied_radius=occupied_radius,
            clearance=self.config.spawn_clearance,
            what=what,
            where=f"scenario {self.name!r}",
        )


S = TypeVar("S", bound=type[Scenario])

#: name -> Scenario subclass
SCENARIOS: dict[str, type[Scenario]] = {}


def register_scenario(cls: S) -> S:
    """Class decorator: make ``cls`` available to :func:`make_scenario` under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} needs a non-empty 'name'")
    SCENARIOS[cls.name] = cls
    return cls


def available_scenarios() -> list[str]:
    """Names accepted by :func:`make_scenario`, sorted."""
    _load_builtin()
    return sorted(SCENARIOS)


def make_scenario(name: str, config: CrowdConfig | None = None) -> Scenario:
    """Instantiate a registered scenario.

    Raises:
        ConfigError: ``name`` is unknown (the message lists the valid ones).
    """
    _load_builtin()
    if name not in SCENARIOS:
        raise ConfigError(f"unknown scenario {name!r}; valid: {', '.join(sorted(SCENARIOS))}")
    return SCENARIOS[name](config or CrowdConfig(scenario=name))


def compiled_exit_region(scenario: Scenario) -> np.ndarray:
    """``[flag, radius, half_x, half_y]`` of :meth:`Scenario.exit_region` for compiled tests.

    The flag is 1 where the region stands for :meth:`Scenario.outside`: both come from the same
    class (a subclass that redefines only ``outside`` gets flag 0, and its own test decides).
    """
    cls = type(scenario)
    owner = next(c for c in cls.__mro__ if "exit_region" in vars(c))
    region = scenario.exit_region()
    if region is None or cls.outside is not vars(owner).get("outside"):
        return np.zeros(4)
    return np.array([1.0, *region], dtype=np.float64)


def _load_builtin() -> None:
    # The replay scenarios live beside the replay behaviour; importing registers them.
    import crowdnav_geo.crowd.replay  # noqa: F401


def _uniform_box(x_range: tuple[float, float], y_range: tuple[float, float]) -> object:
    def propose(rng: np.random.Generator, k: int) -> np.ndarray:
        return np.column_stack([rng.uniform(*x_range, size=k), rng.uniform(*y_range, size=k)])

    return propose


def _robots_on_circle(num_robots: int, radius: float) -> tuple[np.ndarray, np.ndarray]:
    angles = -math.pi / 2 + 2 * math.pi * np.arange(num_robots) / max(num_robots, 1)
    starts = radius * np.column_stack([np.cos(angles), np.sin(angles)])
    return starts, -starts


@register_scenario
class CircleCrossingScenario(Scenario):
    """CrowdNav's circle crossing: everyone starts on a circle and walks to the opposite point.

    Humans spawn at a uniform angle on a circle of ``layout.circle_radius`` (4 m) plus uniform noise
    of ``±layout.spawn_noise`` in x and y; the goal is the start mirrored through the centre. Robot
    ``i`` starts at angle ``-90° + 360° i / R`` (robot 0 at ``(0, -r)``) and heads for the opposite
    point. There are no walls.
    """

    name = "circle_crossing"

    def generate(
        self, rng: np.random.Generator, num_humans: int, num_robots: int
    ) -> ScenarioLayout:
        """Return circle-crossing spawns and goals drawn from ``rng``."""
        radius, noise = self.config.layout.circle_radius, self.config.layout.spawn_noise
        layout = ScenarioLayout()
        layout.robot_starts, layout.robot_goals = _robots_on_circle(num_robots, radius)

        def propose(rng: np.random.Generator, k: int) -> np.ndarray:
            angle = rng.uniform(0.0, 2 * math.pi, size=k)
            jitter = rng.uniform(-noise, noise, size=(k, 2))
            return radius * np.column_stack([np.cos(angle), np.sin(angle)]) + jitter

        # Goals mirror starts, so keeping starts apart also keeps goals apart.
        robots = np.concatenate([layout.robot_starts, layout.robot_goals])
        starts = self._place(
            rng,
            propose,
            num_humans,
            self.config.human_radius,
            layout,
            robots,
            self.config.robot_radius,
        )
        layout.human_starts, layout.human_goals = starts, -starts
        return layout

    def new_goals(
        self, rng: np.random.Generator, positions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """Walk back across the circle from where they are, with fresh noise."""
        noise = self.config.layout.spawn_noise
        return np.asarray(-positions + rng.uniform(-noise, noise, size=positions.shape))

    def random_goals(
        self, rng: np.random.Generator, positions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """A uniform point on the circle, with spawn noise (CrowdNav++'s random goal change)."""
        radius, noise = self.config.layout.circle_radius, self.config.layout.spawn_noise
        angle = rng.uniform(0.0, 2 * math.pi, size=len(positions))
        jitter = rng.uniform(-noise, noise, size=positions.shape)
        return radius * np.column_stack([np.cos(angle), np.sin(angle)]) + jitter

    def entries(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Enter at a uniform angle outside the circle, heading for the opposite point on it."""
        lay = self.config.layout
        angle = rng.uniform(0.0, 2 * math.pi, size=count)
        unit = np.empty((count, 2))  # np.column_stack, minus its wrappers
        unit[:, 0] = np.cos(angle)  # (on contiguous arrays, as numpy's vector loops need)
        unit[:, 1] = np.sin(angle)
        jitter = rng.uniform(-lay.spawn_noise, lay.spawn_noise, size=(count, 2))
        return (lay.circle_radius + lay.exit_margin) * unit, -lay.circle_radius * unit + jitter

    def outside(self, positions: np.ndarray) -> np.ndarray:
        """Beyond ``circle_radius + exit_margin`` from the centre."""
        lay = self.config.layout
        return np.asarray(np.abs(positions) > lay.circle_radius + lay.exit_margin)

    def exit_region(self) -> tuple[float, float, float]:
        """The circle of :meth:`outside`."""
        lay = self.config.layout
        return lay.circle_radius + lay.exit_margin, math.inf, math.inf


@register_scenario
class SquareCrossingScenario(Scenario):
    """CrowdNav's square crossing: start on a random side of a square, goal on the other side.

    A human starts at ``x = ±U(0, w/2)``, ``y = U(-w/2, w/2)`` and its goal has the opposite sign of
    ``x`` (``w = layout.square_width``, 10 m). Robots cross it as in circle crossing.
    """

    name = "square_crossing"

    def _side_points(self, rng: np.random.Generator, k: int, sign: np.ndarray) -> np.ndarray:
        width = self.config.layout.square_width
        return np.column_stack(
            [sign * rng.uniform(0, width / 2, size=k), rng.uniform(-width / 2, width / 2, size=k)]
        )

    def generate(
        self, rng: np.random.Generator, num_humans: int, num_robots: int
    ) -> ScenarioLayout:
        """Return square-crossing spawns and goals drawn from ``rng``."""
        width = self.config.layout.square_width
        layout = ScenarioLayout()
        layout.robot_starts, layout.robot_goals = _robots_on_circle(num_robots, width / 2 - 1.0)
        robots = np.concatenate([layout.robot_starts, layout.robot_goals])
        signs = np.where(rng.random(num_humans) < 0.5, -1.0, 1.0)
        starts, goals = np.zeros((num_humans, 2)), np.zeros((num_humans, 2))
        for sign in (-1.0, 1.0):
            chosen = np.flatnonzero(signs == sign)
            side = np.full(1, sign)
            starts[chosen] = self._place(
                rng,
                lambda r, k, s=side: self._side_points(r, k, np.repeat(s, k)),
                len(chosen),
                self.config.human_radius,
                layout,
                np.concatenate([robots, starts[signs != sign]]),
                self.config.robot_radius,
            )
            goals[chosen] = self._place(
                rng,
                lambda r, k, s=side: self._side_points(r, k, np.repeat(-s, k)),
                len(chosen),
                self.config.human_radius,
                layout,
                np.concatenate([robots, goals[signs != sign]]),
                self.config.robot_radius,
                what="human goal",
            )
        layout.human_starts, layout.human_goals = starts, goals
        return layout

    def new_goals(
        self, rng: np.random.Generator, positions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """A fresh point on the other side of the square."""
        sign = np.where(positions[:, 0] >= 0, -1.0, 1.0)
        return self._side_points(rng, len(positions), sign)

    def entries(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Enter beyond the left or right edge, heading for a point on the other side."""
        lay = self.config.layout
        sign = np.where(rng.random(count) < 0.5, -1.0, 1.0)
        y = rng.uniform(-lay.square_width / 2, lay.square_width / 2, size=count)
        starts = np.column_stack([sign * (lay.square_width / 2 + lay.exit_margin), y])
        return starts, self._side_points(rng, count, -sign)

    def outside(self, positions: np.ndarray) -> np.ndarray:
        """Beyond ``exit_margin`` outside the square."""
        lay = self.config.layout
        edge = lay.square_width / 2 + lay.exit_margin
        return np.asarray((np.abs(positions.real) > edge) | (np.abs(positions.imag) > edge))

    def exit_region(self) -> tuple[float, float, float]:
        """The square of :meth:`outside`."""
        edge = self.config.layout.square_width / 2 + self.config.layout.exit_margin
        return math.inf, edge, edge


def _wall_box(x0: float, x1: float, y0: float, y1: float) -> list[list[list[float]]]:
    return [
        [[x0, y0], [x1, y0]],
        [[x1, y0], [x1, y1]],
        [[x1, y1], [x0, y1]],
        [[x0, y1], [x0, y0]],
    ]


@register_scenario
class CorridorScenario(Scenario):
    """A bidirectional corridor: two long walls, pedestrians walking both ways.

    The corridor spans ``x in [-L/2, L/2]``, ``y in [-W/2, W/2]`` (``layout.corridor_length``,
    ``layout.corridor_width``), open at both ends. Even-numbered humans walk towards +x, odd ones
    towards -x; each starts anywhere along it and aims at a point 0.5 m before the far end. Robots
    start near one end (even robots at -x) and cross to the other.
    """

    name = "corridor"

    def _walls(self) -> np.ndarray:
        half_l, half_w = (
            self.config.layout.corridor_length / 2,
            self.config.layout.corridor_width / 2,
        )
        return np.array(
            [[[-half_l, -half_w], [half_l, -half_w]], [[-half_l, half_w], [half_l, half_w]]]
        )

    def _end_points(self, rng: np.random.Generator, k: int, sign: np.ndarray) -> np.ndarray:
        half_l, half_w = (
            self.config.layout.corridor_length / 2,
            self.config.layout.corridor_width / 2,
        )
        margin = self.config.human_radius + self.config.spawn_clearance + 0.05
        y = rng.uniform(-half_w + margin, half_w - margin, size=k)
        return np.column_stack([sign * (half_l - 0.5), y])

    def generate(
        self, rng: np.random.Generator, num_humans: int, num_robots: int
    ) -> ScenarioLayout:
        """Return corridor walls, spawns and goals drawn from ``rng``."""
        half_l, half_w = (
            self.config.layout.corridor_length / 2,
            self.config.layout.corridor_width / 2,
        )
        layout = ScenarioLayout(walls=self._walls())
        robot_sign = np.where(np.arange(num_robots) % 2 == 0, -1.0, 1.0)
        end = half_l - 1.0
        starts_r: list[np.ndarray] = []
        goals_r: list[np.ndarray] = []
        for i in range(num_robots):
            box_start = _uniform_box(
                (robot_sign[i] * end - 0.5, robot_sign[i] * end + 0.5), (-half_w, half_w)
            )
            box_goal = _uniform_box(
                (-robot_sign[i] * end - 0.5, -robot_sign[i] * end + 0.5), (-half_w, half_w)
            )
            radius = self.config.robot_radius
            occupied = np.array(starts_r).reshape(-1, 2)
            starts_r.append(
                self._place(rng, box_start, 1, radius, layout, occupied, radius, "robot")[0]
            )
            occupied = np.array(goals_r).reshape(-1, 2)
            goals_r.append(
                self._place(rng, box_goal, 1, radius, layout, occupied, radius, "robot goal")[0]
            )
        layout.robot_starts = np.array(starts_r).reshape(-1, 2)
        layout.robot_goals = np.array(goals_r).reshape(-1, 2)
        robots = np.concatenate([layout.robot_starts, layout.robot_goals])
        starts = self._place(
            rng,
            _uniform_box((-half_l + 0.5, half_l - 0.5), (-half_w, half_w)),
            num_humans,
            self.config.human_radius,
            layout,
            robots,
            self.config.robot_radius,
        )
        sign = np.where(np.arange(num_humans) % 2 == 0, 1.0, -1.0)
        layout.human_starts = starts
        layout.human_goals = self._end_points(rng, num_humans, sign)
        return layout

    def new_goals(
        self, rng: np.random.Generator, positions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """Turn round: a point before the opposite end."""
        return self._end_points(rng, len(goals), -np.sign(goals[:, 0]))

    def entries(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Enter beyond either open end, in line with the corridor, heading for the other end."""
        lay = self.config.layout
        sign = np.where(rng.random(count) < 0.5, -1.0, 1.0)
        goals = self._end_points(rng, count, -sign)
        starts = self._end_points(rng, count, sign)
        starts[:, 0] = sign * (lay.corridor_length / 2 + lay.exit_margin)
        return starts, goals

    def outside(self, positions: np.ndarray) -> np.ndarray:
        """Beyond ``exit_margin`` past either open end."""
        lay = self.config.layout
        return np.asarray(np.abs(positions.real) > lay.corridor_length / 2 + lay.exit_margin)

    def exit_region(self) -> tuple[float, float, float]:
        """The open ends of :meth:`outside`."""
        lay = self.config.layout
        return math.inf, lay.corridor_length / 2 + lay.exit_margin, math.inf

    def steering_targets(self, positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Walkers outside the corridor whose goal lies in it aim into its nearer mouth first.

        Otherwise someone pushed aside outside the corridor would walk along the outer face of a
        wall. The mouth point is 1 m inside the end, at the walker's height kept 0.5 m off the
        walls; a walker beside the mouth or behind a wall first aims 0.7 m in front of it.
        """
        lay = self.config.layout
        half_l, half_w = lay.corridor_length / 2, lay.corridor_width / 2
        lane = half_w - self.config.human_radius - 0.5
        side = np.sign(positions.real)
        outside = (np.abs(positions.real) > half_l) | (np.abs(positions.imag) > half_w)
        entering = outside & (np.abs(goals.real) <= half_l)
        height = np.clip(positions.imag, -lane, lane)
        beside = np.abs(positions.imag) > half_w - self.config.human_radius
        ahead = np.where(beside, half_l + 0.7, half_l - 1.0)
        return np.where(entering, side * ahead + 1j * height, goals)


@register_scenario
class DoorwayScenario(Scenario):
    """A bottleneck: two rooms joined by one door, pedestrians crossing both ways.

    The rooms fill ``x in [-L/2, L/2]``, ``y in [-W/2, W/2]`` (``layout.room_length``,
    ``layout.room_width``), closed by walls, with a dividing wall at ``x = 0`` that has a gap of
    ``layout.door_width`` centred on ``y = 0``. Two of every three humans go left to right, the
    third right to left; robots go left to right. A pedestrian not yet 0.3 m into its goal's room
    steers at a point 0.6 m past the door, in the right-hand half of the door for its direction
    (opposite streams would otherwise meet head-on and deadlock), and then at its goal.
    """

    name = "doorway"

    def _walls(self) -> np.ndarray:
        lay = self.config.layout
        half_l, half_w, half_d = lay.room_length / 2, lay.room_width / 2, lay.door_width / 2
        walls = _wall_box(-half_l, half_l, -half_w, half_w)
        walls += [[[0.0, -half_w], [0.0, -half_d]], [[0.0, half_d], [0.0, half_w]]]
        return np.array(walls, dtype=np.float64)

    def _room(self, sign: float) -> object:
        lay = self.config.layout
        half_l, half_w = lay.room_length / 2, lay.room_width / 2
        x_range = (0.3, half_l - 0.3) if sign > 0 else (-half_l + 0.3, -0.3)
        return _uniform_box(x_range, (-half_w + 0.3, half_w - 0.3))

    def generate(
        self, rng: np.random.Generator, num_humans: int, num_robots: int
    ) -> ScenarioLayout:
        """Return doorway walls, spawns and goals drawn from ``rng``."""
        layout = ScenarioLayout(walls=self._walls())
        r_human, r_robot = self.config.human_radius, self.config.robot_radius
        layout.robot_starts = self._place(
            rng, self._room(-1), num_robots, r_robot, layout, what="robot"
        )
        layout.robot_goals = self._place(
            rng, self._room(1), num_robots, r_robot, layout, what="robot goal"
        )
        robots = np.concatenate([layout.robot_starts, layout.robot_goals])
        sign = np.where(np.arange(num_humans) % 3 == 2, 1.0, -1.0)  # side each human starts on
        starts, goals = np.zeros((num_humans, 2)), np.zeros((num_humans, 2))
        for side in (-1.0, 1.0):
            chosen = np.flatnonzero(sign == side)
            starts[chosen] = self._place(
                rng,
                self._room(side),
                len(chosen),
                r_human,
                layout,
                np.concatenate([robots, starts[sign != side]]),
                r_robot,
            )
            goals[chosen] = self._place(
                rng,
                self._room(-side),
                len(chosen),
                r_human,
                layout,
                np.concatenate([robots, goals[sign != side]]),
                r_robot,
                what="human goal",
            )
        layout.human_starts, layout.human_goals = starts, goals
        return layout

    def new_goals(
        self, rng: np.random.Generator, positions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """A fresh point in the other room."""
        out = np.zeros_like(goals)
        for i, x in enumerate(goals[:, 0]):
            out[i] = np.asarray(self._room(-1.0 if x > 0 else 1.0)(rng, 1))[0]  # type: ignore[operator]
        return out

    def steering_targets(self, positions: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Aim through the door while still in the wrong room."""
        heading = np.sign(goals.real)  # +1: walking to the right room
        wrong_room = positions.real * heading < 0.3  # not yet 0.3 m past the dividing wall
        # Keep right: walkers towards +x use the door's lower half, towards -x its upper half, so
        # that two opposite streams do not meet head-on in the doorway and deadlock.
        lane = -heading * self.config.layout.door_width / 4
        return np.where(wrong_room, heading * 0.6 + 1j * lane, goals)
