"""Trajectory windows from the simulator's own crowds, for forecasters that run in simulation.

CrowdNav++ trains its predictor on its simulator's trajectories; this module does the same for
ours. A *source* names the scenarios, the pedestrian behaviour and a range of episode seeds::

    sim:circle_crossing+corridor:social_force:1000000-1000199

Each seed runs one episode of one scenario (cycling through the ``+``-separated scenarios and
the crowd sizes of :data:`CROWD_SIZES`) for :data:`EPISODE_SECONDS`, with one visible robot that
walks straight to its goal at 1 m/s so that the pedestrians react to a robot as they do in the
environment. Positions are sampled every 0.4 s (the forecaster frame period) and cut into
20-frame windows like an ETH/UCY recording. Seeds ``s`` with ``s % 5 == 4`` are the validation
part, the others the training part, so the two never share an episode.

The seed ranges of the shipped weights start at :data:`SIM_SEED_BASE` (10^6), far from the seeds
the environment's evaluations use (0-99999), so training and test episodes are disjoint.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crowdnav_geo.data.reader import Trajectories
from crowdnav_geo.data.recordings import FRAME_ID_STEP, FRAME_PERIOD_S
from crowdnav_geo.data.windows import WindowSet, build_windows, concatenate_windows
from crowdnav_geo.errors import ConfigError

#: Seeds at or above this are reserved for simulated training data.
SIM_SEED_BASE = 1_000_000
#: Crowd sizes cycled through by consecutive seeds of a circle/square-crossing source.
CROWD_SIZES = (5, 10, 15, 20)
#: Simulated seconds per episode.
EPISODE_SECONDS = 40.0
_PREFIX = "sim"


@dataclass(frozen=True)
class SimSource:
    """A simulated training source.

    Attributes:
        scenarios: Scenario names (``circle_crossing``, ``corridor``, ``doorway``, ...).
        behavior: Pedestrian behaviour (``social_force`` or ``orca``).
        first_seed: First episode seed (inclusive).
        last_seed: Last episode seed (inclusive).
    """

    scenarios: tuple[str, ...]
    behavior: str
    first_seed: int
    last_seed: int

    @classmethod
    def parse(cls, text: str) -> SimSource:
        """Parse ``sim:<scenario>[+<scenario>...]:<behavior>:<first>-<last>``."""
        parts = text.split(":")
        if len(parts) != 4 or parts[0] != _PREFIX:
            raise ConfigError(
                f"simulated source {text!r}: expected "
                "'sim:<scenario>[+<scenario>...]:<behavior>:<first seed>-<last seed>'"
            )
        _, scenarios, behavior, seeds = parts
        first, _, last = seeds.partition("-")
        try:
            first_seed, last_seed = int(first), int(last)
        except ValueError:
            raise ConfigError(
                f"simulated source {text!r}: seed range {seeds!r} is not '<first>-<last>'"
            ) from None
        if first_seed < 0 or last_seed < first_seed:
            raise ConfigError(f"simulated source {text!r}: empty or negative seed range")
        names = tuple(s for s in scenarios.split("+") if s)
        if not names or not behavior:
            raise ConfigError(f"simulated source {text!r}: needs a scenario and a behaviour")
        return cls(names, behavior, first_seed, last_seed)

    def __str__(self) -> str:
        return (
            f"{_PREFIX}:{'+'.join(self.scenarios)}:{self.behavior}:"
            f"{self.first_seed}-{self.last_seed}"
        )

    def seeds(self, part: str) -> list[int]:
        """Episode seeds of ``part`` (``train``: ``s % 5 != 4``; ``val``: ``s % 5 == 4``)."""
        if part not in ("train", "val"):
            raise ConfigError(f"a simulated source has parts 'train' and 'val', not {part!r}")
        seeds = range(self.first_seed, self.last_seed + 1)
        return [s for s in seeds if (s % 5 == 4) == (part == "val")]


def is_sim_source(scene: str) -> bool:
    """Whether a training ``scene`` names a simulated source rather than an ETH/UCY split."""
    return scene.startswith(_PREFIX + ":")


def simulate_episode(scenario: str, behavior: str, num_humans: int, seed: int) -> Trajectories:
    """Run one episode and return its pedestrians' positions every 0.4 s.

    Args:
        scenario: Scenario name.
        behavior: Pedestrian behaviour name.
        num_humans: Pedestrians in the episode.
        seed: Seeds the episode's generator.

    Returns:
        Rows of the pedestrians present at each frame (frame ids 10 apart, ped = slot index).
    """
    from crowdnav_geo.crowd import CrowdSimulation

    sim = CrowdSimulation(
        {
            "scenario": scenario,
            "behavior": behavior,
            "num_humans": num_humans,
            "dt": FRAME_PERIOD_S,
            "frame_period": FRAME_PERIOD_S,
        }
    )
    sim.reset(np.random.default_rng(seed), num_robots=1)
    frames, peds, rows = [], [], []
    for step in range(round(EPISODE_SECONDS / FRAME_PERIOD_S)):
        humans = sim.humans
        present = np.flatnonzero(humans.present)
        frames.append(np.full(len(present), step * FRAME_ID_STEP, dtype=np.int64))
        peds.append(present.astype(np.int64))
        rows.append(np.asarray(humans.positions, dtype=np.float64)[present])
        robot = sim.robots
        to_goal = robot.goals[0] - robot.positions[0]
        distance = float(np.hypot(*to_goal))
        velocity = to_goal / max(distance, 1e-9) * min(1.0, distance / FRAME_PERIOD_S)
        sim.step(velocity[None])
    return Trajectories(
        frames=np.concatenate(frames),
        peds=np.concatenate(peds),
        xy=np.concatenate(rows).reshape(-1, 2),
        path=Path(f"{scenario}-{behavior}-{seed}"),
    )


def crowd_size(scenario: str, seed: int) -> int:
    """Pedestrians of episode ``seed``: cycles through :data:`CROWD_SIZES`."""
    del scenario  # every scenario cycles the same sizes
    return CROWD_SIZES[seed % len(CROWD_SIZES)]


def simulated_windows(source: str | SimSource, part: str, window_stride: int = 2) -> WindowSet:
    """Windows of a simulated source's ``train`` or ``val`` part.

    Args:
        source: A :class:`SimSource` or its text form.
        part: ``train`` or ``val``.
        window_stride: Keep every this-many-th window start (consecutive windows overlap in 19
            of 20 frames, so 2 loses little and halves training time).

    Returns:
        All episodes' windows, padded to the widest.
    """
    spec = source if isinstance(source, SimSource) else SimSource.parse(source)
    if window_stride < 1:
        raise ConfigError(f"window_stride must be >= 1, got {window_stride}")
    sets = []
    for index, seed in enumerate(spec.seeds(part)):
        scenario = spec.scenarios[index % len(spec.scenarios)]
        trajectories = simulate_episode(scenario, spec.behavior, crowd_size(scenario, seed), seed)
        windows = build_windows(trajectories, name=trajectories.path.name)
        sets.append(windows.subset(np.arange(0, len(windows), window_stride)))
    if not sets:
        raise ConfigError(f"simulated source {spec}: no seeds in its {part} part")
    return concatenate_windows(sets)
