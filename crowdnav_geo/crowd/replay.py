"""Dataset replay: ETH/UCY pedestrians as kinematic bodies that follow their recordings.

Each pedestrian of the recording becomes a kinematic pymunk body. Its position at any time is the
linear interpolation of its recorded positions on the 0.4 s frame grid (gaps inside a track are
interpolated too); it enters the scene at its first recorded frame and leaves after its last one.
Kinematic bodies push robots but are never pushed.

**Reactive replay** (``config.replay.reactive``): a replayed pedestrian switches to social force
when a robot comes within ``reactive_radius`` of it: its body becomes dynamic and it walks under
the Helbing & Molnár force towards a *carrot*, its own recorded position ``rejoin_lead`` seconds
ahead, with desired speed ``|carrot - position| / rejoin_lead``; following a carrot on its own path
makes the deviation decay with time constant ``rejoin_lead``. While a robot is within
``rejoin_radius`` it is repelled by robots, walls and other pedestrians; farther away it is repelled
by robots and walls only, so that the recorded neighbours it walked beside (groups walk closer than
the social force allows) do not keep it off its path. Once every robot is beyond ``rejoin_radius``
and the pedestrian is within ``rejoin_tolerance`` of its recorded position, it snaps back to the
recording and is kinematic again. It still leaves at its recorded last frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from crowdnav_geo.crowd.behavior import (
    AgentState,
    HumanBehavior,
    SocialForceCrowd,
    register_behavior,
)
from crowdnav_geo.crowd.config import CrowdConfig
from crowdnav_geo.crowd.layout import ScenarioLayout, place_without_overlap
from crowdnav_geo.crowd.scenarios import Scenario, register_scenario
from crowdnav_geo.data.recordings import FRAME_ID_STEP  # 10 frame ids (0.4 s) between frames
from crowdnav_geo.errors import DatasetError

#: [m] extra gap between a robot's start and the pedestrians of its first step: the distance a
#: robot covers in one 0.4 s step at the default 1 m/s, so no first action can touch them.
ROBOT_START_MARGIN_M = 0.4
#: [m] depth of the band inside the near side of the pedestrians' area where robots start.
START_BAND_M = 1.5


@dataclass(frozen=True)
class RecordingTracks:
    """One recording resampled on its frame grid.

    Attributes:
        name: Recording name (``"biwi_eth"``...).
        times: ``[F]`` s, recording time of each grid frame (frame id x 0.04 s).
        positions: complex ``[F, P]`` m (0 where absent).
        present: ``bool [F, P]`` inside the pedestrian's recorded lifetime.
        ped_ids: ``[P]`` recorded pedestrian ids.
    """

    name: str
    times: np.ndarray
    positions: np.ndarray
    present: np.ndarray
    ped_ids: np.ndarray

    @property
    def first_times(self) -> np.ndarray:
        """``[P]`` s first recorded time of each pedestrian."""
        return np.asarray(self.times[np.argmax(self.present, axis=0)])

    @property
    def last_times(self) -> np.ndarray:
        """``[P]`` s last recorded time of each pedestrian."""
        last = len(self.times) - 1 - np.argmax(self.present[::-1], axis=0)
        return np.asarray(self.times[last])

    def at(self, time: float, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolated positions (complex ``[k]`` m) and presence (``bool [k]``) at ``time`` s."""
        times = self.times
        if time < times[0] or time > times[-1]:
            return np.zeros(len(columns), np.complex128), np.zeros(len(columns), bool)
        k = min(int(np.searchsorted(times, time, side="right")) - 1, len(times) - 2)
        k = max(k, 0)
        alpha = (time - times[k]) / (times[k + 1] - times[k])
        if alpha <= 1e-9:
            return self.positions[k, columns], self.present[k, columns]
        if alpha >= 1 - 1e-9:
            return self.positions[k + 1, columns], self.present[k + 1, columns]
        before, after = self.positions[k, columns], self.positions[k + 1, columns]
        present = self.present[k, columns] & self.present[k + 1, columns]
        return before + alpha * (after - before), present


def tracks_from_trajectories(
    name: str, frames: np.ndarray, peds: np.ndarray, xy: np.ndarray
) -> RecordingTracks:
    """Resample rows ``(frame, ped, x, y)`` onto the recording's 10-frame-id grid.

    Raises:
        DatasetError: An empty recording.
    """
    if len(frames) == 0:
        raise DatasetError(f"recording {name!r} has no rows")
    grid = np.arange(frames.min(), frames.max() + 1, FRAME_ID_STEP)
    ped_ids = np.unique(peds)
    positions = np.zeros((len(grid), len(ped_ids)), np.complex128)
    present = np.zeros((len(grid), len(ped_ids)), bool)
    order = np.lexsort((frames, peds))
    frames, peds, xy = frames[order], peds[order], xy[order]
    bounds = [*np.searchsorted(peds, ped_ids, side="left").tolist(), len(peds)]
    for column in range(len(ped_ids)):
        f = frames[bounds[column] : bounds[column + 1]]
        p = xy[bounds[column] : bounds[column + 1]]
        inside = (grid >= f[0]) & (grid <= f[-1])
        g = grid[inside]
        positions[inside, column] = np.interp(g, f, p[:, 0]) + 1j * np.interp(g, f, p[:, 1])
        present[inside, column] = True
    from crowdnav_geo.data import FRAME_ID_PERIOD_S

    return RecordingTracks(name, grid * FRAME_ID_PERIOD_S, positions, present, ped_ids)


@cache
def _load_tracks_cached(name: str, path: str) -> RecordingTracks:
    from crowdnav_geo.data import read_trajectories

    trajectories = read_trajectories(path)
    return tracks_from_trajectories(name, trajectories.frames, trajectories.peds, trajectories.xy)


def load_tracks(recording: str, data_root: str | Path | None = None) -> RecordingTracks:
    """Read and resample one ETH/UCY recording (cached per file).

    Raises:
        DatasetNotFoundError: The recording's file is missing (the message says how to fetch it).
        ConfigError: ``recording`` is not one of the eight names.
    """
    from crowdnav_geo.data import recording_path

    path = recording_path(recording, "all_data", data_root)
    return _load_tracks_cached(recording, str(path))


@register_behavior
class ReplayBehavior(HumanBehavior):
    """Pedestrians replay an ETH/UCY recording, optionally reacting to robots (see module doc)."""

    name = "replay"
    changes_presence: ClassVar[bool] = True
    mutable_state = ("reacting",)

    def reset(self, scenario: Scenario, layout: ScenarioLayout, rng: np.random.Generator) -> None:
        """Take the recording window chosen by the replay scenario."""
        if not isinstance(scenario, ReplayScenario):
            raise TypeError("the replay behaviour runs only in a replay scenario")
        self.scenario = scenario
        self.tracks = scenario.tracks
        self.columns = scenario.columns
        self.start_time = scenario.start_time
        self.num_humans = len(self.columns)
        self.num_robots = len(layout.robot_starts)
        self.reacting = np.zeros(self.num_humans, dtype=bool)
        self.crowd = SocialForceCrowd(self.config, layout, self.num_robots)
        self.crowd.prepare(self.num_humans)
        last = (
            len(self.tracks.times) - 1 - np.argmax(self.tracks.present[::-1, self.columns], axis=0)
        )
        self.goals = self.tracks.positions[last, self.columns]
        self.max_speeds = np.full(self.num_humans, 2.0)  # [m/s] while reacting (ours)
        self._parked = self.parked_positions()
        self._at_time = np.nan
        self._at_value: tuple[np.ndarray, np.ndarray] = (
            self._parked,
            np.zeros(self.num_humans, bool),
        )

    def _recorded(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        if time != self._at_time:
            positions, present = self.tracks.at(self.start_time + time, self.columns)
            self._at_value = (np.where(present, positions, self._parked), present)
            self._at_time = time
        return self._at_value

    def recorded_history(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The recording before the episode start (``times [T]`` s, negative, oldest first).

        Returns:
            ``(positions complex [T, H] m, present bool [T, H])``; absent pedestrians (before
            their first recorded frame, or before the recording began) are parked.
        """
        positions = np.empty((len(times), self.num_humans), np.complex128)
        present = np.empty((len(times), self.num_humans), bool)
        for k, time in enumerate(np.asarray(times, np.float64)):
            at, present[k] = self.tracks.at(self.start_time + float(time), self.columns)
            positions[k] = np.where(present[k], at, self._parked)
        return positions, present

    def present(self, time: float) -> np.ndarray:
        """Who is inside their recorded lifetime at ``time`` [s] since reset."""
        return self._recorded(time)[1].copy()

    def kinematic(self) -> np.ndarray:
        """Replaying pedestrians (all but those reacting to a robot)."""
        return ~self.reacting

    def kinematic_positions(self, time: float) -> np.ndarray:
        """Recorded positions at ``time``; parked positions for absent pedestrians."""
        return self._recorded(time)[0]

    def update(self, state: AgentState, rng: np.random.Generator) -> None:
        """Switch pedestrians between replaying and reacting (reactive mode only)."""
        replay = self.config.replay
        if not replay.reactive or self.num_robots == 0:
            return
        positions, _ = state.humans
        recorded, present = self._recorded(state.time)
        robots = state.positions[: self.num_robots]
        nearest = np.abs(positions[:, None] - robots[None, :]).min(axis=1)
        start = present & ~self.reacting & (nearest < replay.reactive_radius)
        back = np.abs(positions - recorded) < replay.rejoin_tolerance
        stop = self.reacting & (~present | ((nearest > replay.rejoin_radius) & back))
        self.reacting = (self.reacting | start) & ~stop

    def target_velocities(self, state: AgentState, horizon: float) -> np.ndarray:
        """Social-force velocity of reacting pedestrians (others are kinematic)."""
        if not self.reacting.any():
            return np.zeros(self.num_humans, np.complex128)
        lead = self.config.replay.rejoin_lead
        positions, _ = state.humans
        carrot, present = self._recorded(state.time + lead)
        current, present_now = self._recorded(state.time)
        carrot = np.where(present, carrot, current)
        desired = np.abs(carrot - positions) / lead
        sources_present = np.concatenate([np.ones(self.num_robots, bool), present_now])
        robots = state.positions[: self.num_robots]
        nearest = np.abs(positions[:, None] - robots[None, :]).min(axis=1)
        rejoining = nearest > self.config.replay.rejoin_radius
        return self.crowd.velocities(
            state,
            carrot,
            desired,
            self.max_speeds,
            self.reacting,
            sources_present,
            horizon,
            robots_only=rejoining,
        )


class ReplayScenario(Scenario):
    """Replay of one ETH/UCY recording (``replay_<recording>``) or scene (``replay_<scene>``).

    The episode starts at ``config.replay.start_time`` of the recording (default: a random frame
    that leaves ``window`` seconds of data) and holds the pedestrians who appear within
    ``window`` seconds. Robots cross the area the pedestrians use (5th-95th percentile box of their
    positions) along its longer side, starting clear of everyone present.
    """

    recordings: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: CrowdConfig) -> None:
        super().__init__(config)
        self.tracks: RecordingTracks
        self.columns = np.zeros(0, dtype=np.int64)
        self.start_time = 0.0

    def make_behavior(self) -> HumanBehavior:
        """The replay behaviour."""
        return ReplayBehavior(self.config)

    def _occupied_early(
        self, tracks: RecordingTracks, columns: np.ndarray, start: float
    ) -> np.ndarray:
        """Recorded positions ``[N, 2]`` m of the window's pedestrians early in the episode.

        Every position a pedestrian present at ``start``, or entering soon after, takes during
        the first control step and one frame more (sampled every 0.05 s): a robot placed clear of
        all of them (by ``spawn_clearance + ROBOT_START_MARGIN_M``) neither starts in contact nor
        is walked into during its first step, whatever it does at up to 1 m/s.
        """
        from crowdnav_geo.data import FRAME_PERIOD_S

        horizon = self.config.dt + FRAME_PERIOD_S
        points = []
        for offset in np.arange(0.0, horizon + 1e-9, 0.05):
            positions, present = tracks.at(start + float(offset), columns)
            points.append(positions[present])
        occupied = np.concatenate(points)
        return np.column_stack([occupied.real, occupied.imag])

    def generate(
        self, rng: np.random.Generator, num_humans: int, num_robots: int
    ) -> ScenarioLayout:
        """Pick the recording window and the robots' start and goal (``num_humans`` is ignored)."""
        replay = self.config.replay
        name = self.recordings[0] if len(self.recordings) == 1 else str(rng.choice(self.recordings))
        tracks = load_tracks(name, replay.data_root)
        first, last = float(tracks.times[0]), float(tracks.times[-1])
        if replay.start_time is None:
            latest = max(first, last - replay.window)
            frames = tracks.times[(tracks.times >= first) & (tracks.times <= latest)]
            start = float(frames[rng.integers(len(frames))])
        else:
            start = float(replay.start_time)
            if not first <= start <= last:
                from crowdnav_geo.errors import ConfigError

                raise ConfigError(
                    f"replay.start_time {start} s is outside recording {name!r} "
                    f"({first:.1f} to {last:.1f} s)"
                )
        enters, leaves = tracks.first_times, tracks.last_times
        columns = np.flatnonzero((leaves >= start) & (enters <= start + replay.window))
        self.tracks, self.columns, self.start_time = tracks, columns, start

        positions, present = tracks.at(start, columns)
        parked = 1.0e4 + 10.0 * np.arange(len(columns)) + 0j
        starts = np.where(present, positions, parked)
        layout = ScenarioLayout(recorded_humans=True)
        layout.human_starts = np.column_stack([starts.real, starts.imag])
        layout.human_goals = layout.human_starts.copy()
        window_positions = tracks.positions[:, columns][tracks.present[:, columns]]
        if len(window_positions) == 0:
            window_positions = tracks.positions[tracks.present]
        low = np.percentile(
            np.column_stack([window_positions.real, window_positions.imag]), 5, axis=0
        )
        high = np.percentile(
            np.column_stack([window_positions.real, window_positions.imag]), 95, axis=0
        )
        axis = int(np.argmax(high - low))
        occupied = self._occupied_early(tracks, columns, start)

        # Starts lie in a band up to START_BAND_M inside the near side (a group crossing the side
        # must not block every start); goals lie on the far side.
        band = min(START_BAND_M, 0.25 * float(high[axis] - low[axis]))

        def side(end: int) -> Any:
            def propose(r: np.random.Generator, k: int) -> np.ndarray:
                points = r.uniform(low, high, size=(k, 2))
                if end == 0:
                    points[:, axis] = low[axis] + r.uniform(0.0, band, size=k)
                else:
                    points[:, axis] = high[axis]
                return points

            return propose

        radius = self.config.robot_radius
        where = f"scenario {self.name!r} ({name} at {start:.1f} s)"
        robot_starts = place_without_overlap(
            rng,
            side(0),
            num_robots,
            radius,
            layout,
            occupied=occupied,
            occupied_radius=self.config.human_radius,
            clearance=self.config.spawn_clearance + ROBOT_START_MARGIN_M,
            what="robot",
            where=where,
        )
        layout.robot_starts = robot_starts
        layout.robot_goals = place_without_overlap(
            rng,
            side(1),
            num_robots,
            radius,
            layout,
            clearance=self.config.spawn_clearance,
            what="robot goal",
            where=where,
        )
        return layout


def _register_replay_scenarios() -> None:
    from crowdnav_geo.data import RECORDINGS, SCENES

    named: dict[str, tuple[str, ...]] = {f"replay_{s}": tuple(r) for s, r in SCENES.items()}
    named.update({f"replay_{r}": (r,) for r in RECORDINGS})
    for scenario_name, recordings in named.items():
        doc = f"Replay of ETH/UCY {', '.join(recordings)} (see :class:`ReplayScenario`)."
        class_name = f"Replay{scenario_name.title().replace('_', '')}Scenario"
        cls = type(
            class_name,
            (ReplayScenario,),
            {
                "name": scenario_name,
                "recordings": recordings,
                "__doc__": doc,
                # a module-level name, so that pickle finds the class (type() would say "abc")
                "__module__": __name__,
                "__qualname__": class_name,
            },
        )
        globals()[class_name] = cls
        register_scenario(cls)


_register_replay_scenarios()
