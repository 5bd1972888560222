"""Episode metrics for the robot and the forecasts, and a CrowdNav-style aggregation table.

Forecast quality is scored online: each forecast (made at a forecaster frame, 0.4 s apart) is kept
until its 12-frame horizon has passed, then compared with the positions the pedestrians actually
took. A pedestrian counts in a forecast when it was forecast and present in all 12 future frames.
ADE is the mean over the 12 frames of the Euclidean error [m], FDE the error at the 12th frame;
both are averaged over every scored (forecast, pedestrian) pair. With sampling on, minADE/minFDE
take the best of the K samples per pair (best-of-K, as in Social GAN). Forecasts whose horizon
runs past the end of the episode are not scored.

The intrusion ratio is CrowdNav++'s test metric (``rl/evaluation.py`` and
``crowd_sim/envs/crowd_sim_var_num.py`` of Shuijing725/CrowdNav_Prediction_AttnGraph, commit
3907731): the share of control steps at which the robot's position lies within the robot radius
plus the human's radius of where some human *actually* is during the next
:data:`INTRUSION_HORIZON_S` (5 steps of 0.25 s there), i.e. scored against the true future, not the
forecast, so it is comparable across forecasters (``none`` included). At the episode's end the
last steps are scored on the future that exists. The forecast-based count (the robot inside a
forecast disc, the intrusion reward term) is kept as ``forecast_intrusion_ratio``.

Every scored pair is also counted by the *frames of history seen*: in how many of the 8 observed
frames the pedestrian was present when the forecast was made (1 = it had just appeared; the rest
were filled, see :func:`crowdnav_geo.envs.forecasting.fill_history`). Episode summaries carry that
split and :func:`split_by_frames_seen` pools it over episodes.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from crowdnav_geo.envs.config import OBS_FRAMES, PRED_FRAMES
from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.scoring_numba import MAX_PEDESTRIANS, load_scoring_kernel
from crowdnav_geo.envs.state import CrowdState

#: Look-ahead [s] of the intrusion ratio: CrowdNav++'s ``sim.predict_steps`` (5) x 0.25 s.
INTRUSION_HORIZON_S = 1.25


def intrusion_steps_ahead(dt: float) -> int:
    """Control steps the intrusion ratio looks ahead: ``round(1.25 s / dt)``, at least 1."""
    return max(1, round(INTRUSION_HORIZON_S / dt))


class EpisodeMetrics:
    """Accumulates one episode's robot and forecast metrics.

    Args:
        discomfort_distance: clearance [m] under which a step counts as discomfort.
        dt: control step [s].
    """

    def __init__(self, discomfort_distance: float, dt: float) -> None:
        self.discomfort_distance = discomfort_distance
        self.dt = dt
        self.steps = 0
        self.path_length = 0.0
        self.min_separation = math.inf
        self.discomfort_steps = 0
        self.intrusion_steps = 0
        self.forecast_intrusion_steps = 0
        self._ahead = intrusion_steps_ahead(dt)
        # the intrusion ratio is scored at the episode's end, in one pass: per step, the robot at
        # its start and the humans at its end (states are snapshots, never modified)
        self._intrusion_steps: list[tuple[CrowdState, CrowdState]] = []
        self._pending: deque[tuple[int, HumanForecast, np.ndarray | None]] = deque()
        # ring buffers of the last 12 true frames; frame g (1-based) lives in slots (g - 1) % 12
        # and that + 12, so that any 12 consecutive frames are one slice (no gather to score)
        self._truth: np.ndarray | None = None  # [24, H, 2] m
        self._truth_present: np.ndarray | None = None  # bool [24, H]
        self._frame = 0
        self.forecasts_scored = 0
        self.pairs_scored = 0
        self._ade_sum = 0.0
        self._fde_sum = 0.0
        self._min_ade_sum = 0.0
        self._min_fde_sum = 0.0
        self._sampled_pairs = 0
        # per frames of history seen k = 1..8 (index k): pairs, ADE and FDE sums [m]
        self._seen_pairs = np.zeros(OBS_FRAMES + 1, dtype=np.int64)
        self._seen_ade_sum = np.zeros(OBS_FRAMES + 1)
        self._seen_fde_sum = np.zeros(OBS_FRAMES + 1)

    def record_step(self, previous: CrowdState, state: CrowdState, intruded: bool) -> None:
        """Add one control step that moved the robot from ``previous`` to ``state``.

        Args:
            previous: The state before the step (its robot position opens an intrusion check).
            state: The state after the step.
            intruded: Whether the robot lay inside a forecast disc (the intrusion reward term).
        """
        self.steps += 1
        x1, y1 = state.robot_position.tolist()  # tolist: the cheapest unpacking
        x0, y0 = previous.robot_position.tolist()
        self.path_length += math.hypot(x1 - x0, y1 - y0)
        clearance = state.min_clearance
        self.min_separation = min(self.min_separation, clearance)
        if clearance < self.discomfort_distance:
            self.discomfort_steps += 1
        if intruded:
            self.forecast_intrusion_steps += 1
        self._intrusion_steps.append((previous, state))

    def _score_intrusions(self) -> None:
        """Count the steps whose start lies inside a human in one of the next ``ahead`` states.

        Step t is scored against the humans after steps t .. t + ahead - 1 (those the episode
        has), present humans only, with the robot radius of its start.
        """
        steps, self._intrusion_steps = self._intrusion_steps, []
        if not steps:
            return
        robot = np.array([p.robot_position for p, _ in steps])  # [T, 2]
        robot_radii = np.array([p.robot_radius for p, _ in steps])  # [T]
        humans = np.array([s.human_positions for _, s in steps])  # [T, H, 2]
        if humans.shape[1] == 0:
            return
        present = np.array([s.human_present for _, s in steps])  # [T, H]
        human_radii = np.array([s.human_radii for _, s in steps])  # [T, H]
        hit = np.zeros(len(steps), dtype=bool)
        for lag in range(min(self._ahead, len(steps))):  # humans `lag` steps after the start
            later = slice(lag, None)
            offsets = robot[: len(steps) - lag, None, :] - humans[later]  # [T - lag, H, 2]
            limits = human_radii[later] + robot_radii[: len(steps) - lag, None]
            inside = ((offsets**2).sum(-1) < limits**2) & present[later]
            hit[: len(steps) - lag] |= inside.any(axis=1)
        self.intrusion_steps += int(np.count_nonzero(hit))

    @property
    def needs_frames(self) -> bool:
        """Whether a forecast awaits scoring (else :meth:`skip_frame` may replace record_frame)."""
        return bool(self._pending)

    def skip_frame(self) -> None:
        """Count a new forecaster frame while no forecast awaits scoring (no positions needed)."""
        if self._pending:
            raise RuntimeError("skip_frame with forecasts awaiting their true frames")
        self._frame += 1

    def record_frame(self, positions: np.ndarray, present: np.ndarray) -> None:
        """Add the true positions [H, 2] m at a new forecaster frame; score due forecasts."""
        if not self._pending:  # a forecast made from now on is scored on later frames only
            self._frame += 1
            return
        if self._truth is None or self._truth.shape[1] != len(present):
            self._truth = np.zeros((2 * PRED_FRAMES, len(present), 2))
            self._truth_present = np.zeros((2 * PRED_FRAMES, len(present)), dtype=bool)
        assert self._truth_present is not None
        slot = self._frame % PRED_FRAMES
        self._truth[slot] = self._truth[slot + PRED_FRAMES] = positions
        self._truth_present[slot] = self._truth_present[slot + PRED_FRAMES] = present
        self._frame += 1
        while self._pending and self._pending[0][0] + PRED_FRAMES <= self._frame:
            made_at, forecast, seen = self._pending.popleft()
            self._score(forecast, made_at, seen)

    def record_forecast(self, forecast: HumanForecast, seen: np.ndarray | None = None) -> None:
        """Keep a forecast made at the current frame until its horizon has passed.

        Args:
            forecast: The forecast of every human slot.
            seen: int [H] frames of history seen by each pedestrian (see :func:`frames_seen`);
                None leaves the forecast out of the split by frames seen.
        """
        if forecast.mask.any():
            self._pending.append((self._frame, forecast, seen))

    def _score(self, forecast: HumanForecast, made_at: int, seen: np.ndarray | None) -> None:
        """Score a forecast made at frame ``made_at`` against frames made_at + 1 .. made_at + 12."""
        kernel = load_scoring_kernel()
        peds = forecast.mask.shape[0]
        if kernel is None or forecast.samples is not None or peds > MAX_PEDESTRIANS:
            self._score_numpy(forecast, made_at, seen)
            return
        assert self._truth is not None and self._truth_present is not None
        valid = np.empty(peds, bool)
        ade, fde, sums = np.empty(peds), np.empty(peds), np.empty(2)
        truth, present, start = self._truth, self._truth_present, made_at % PRED_FRAMES
        count = kernel(truth, present, start, forecast.mean, forecast.mask, valid, ade, fde, sums)
        if not count:
            return
        self.forecasts_scored += 1
        self.pairs_scored += count
        self._ade_sum += float(sums[0])
        self._fde_sum += float(sums[1])
        if seen is not None:
            self._add_seen(seen if count == peds else seen[valid], ade[:count], fde[:count], count)

    def _add_seen(self, seen: np.ndarray, ade: np.ndarray, fde: np.ndarray, count: int) -> None:
        """Add ``count`` scored pairs to the split by frames of history seen ``seen`` int [M]."""
        k = np.clip(seen, 0, OBS_FRAMES)
        if int(k.min()) == OBS_FRAMES:  # all seen for 8 frames (the common case): one bin
            # sequential sums, as bincount adds its weights
            self._seen_pairs[OBS_FRAMES] += count
            self._seen_ade_sum[OBS_FRAMES] += float(np.add.accumulate(ade)[-1])
            self._seen_fde_sum[OBS_FRAMES] += float(np.add.accumulate(fde)[-1])
        else:
            self._add_seen_split(k, ade, fde)

    def _score_numpy(self, forecast: HumanForecast, made_at: int, seen: np.ndarray | None) -> None:
        """:meth:`_score` in numpy passes (with samples, or without numba; the kernel's model)."""
        assert self._truth is not None and self._truth_present is not None
        start = made_at % PRED_FRAMES  # frames made_at + 1 .. made_at + 12, oldest first
        truth = self._truth[start : start + PRED_FRAMES]  # [12, H, 2]
        valid = forecast.mask & self._truth_present[start : start + PRED_FRAMES].all(axis=0)
        count = int(np.count_nonzero(valid))
        if not count:
            return
        everyone = count == valid.shape[0]
        truth = truth[:, valid]  # [12, M, 2]; gathered even for all (the sums' order follows it)
        gap = forecast.mean[:, valid] - truth
        errors = np.sqrt(np.einsum("kmi,kmi->km", gap, gap))  # [12, M]
        self.forecasts_scored += 1
        self.pairs_scored += count
        ade, fde = errors.mean(axis=0), errors[-1]
        self._ade_sum += float(ade.sum())
        self._fde_sum += float(fde.sum())
        if seen is not None:
            self._add_seen(seen if everyone else seen[valid], ade, fde, count)
        if forecast.samples is not None:
            sample_errors = np.linalg.norm(
                forecast.samples[:, :, valid] - truth[None], axis=-1
            )  # [S, 12, M]
            self._min_ade_sum += float(sample_errors.mean(axis=1).min(axis=0).sum())
            self._min_fde_sum += float(sample_errors[:, -1].min(axis=0).sum())
            self._sampled_pairs += count

    def _add_seen_split(self, k: np.ndarray, ade: np.ndarray, fde: np.ndarray) -> None:
        """Add pairs' ADE/FDE [m] to the split by frames of history seen ``k`` int [M]."""
        self._seen_pairs += np.bincount(k, minlength=OBS_FRAMES + 1)
        self._seen_ade_sum += np.bincount(k, ade, minlength=OBS_FRAMES + 1)
        self._seen_fde_sum += np.bincount(k, fde, minlength=OBS_FRAMES + 1)

    @property
    def ade(self) -> float:
        """Mean ADE [m] over scored pairs (nan when none was scored)."""
        return self._ade_sum / self.pairs_scored if self.pairs_scored else math.nan

    @property
    def fde(self) -> float:
        """Mean FDE [m] over scored pairs (nan when none was scored)."""
        return self._fde_sum / self.pairs_scored if self.pairs_scored else math.nan

    def step_info(self) -> dict[str, float | int]:
        """Running metrics reported in ``info`` every step.

        ``forecast_ade``/``forecast_fde`` appear once the first forecast has been scored (a NaN
        would make same-seed infos compare unequal).
        """
        info: dict[str, float | int] = {
            "path_length": self.path_length,
            "min_separation": self.min_separation,
            "discomfort_steps": self.discomfort_steps,
            "forecasts_scored": self.forecasts_scored,
        }
        if self.pairs_scored:
            info["forecast_ade"] = self.ade
            info["forecast_fde"] = self.fde
        return info

    def summary(self, outcome: str, nav_time: float) -> dict[str, Any]:
        """The episode summary reported in ``info["episode_metrics"]`` at the end.

        Forecast metrics that could not be computed (nothing scored, or sampling off) are None,
        not NaN, so that same-seed summaries compare equal.

        Args:
            outcome: "success", "collision" or "timeout".
            nav_time: simulated time at the end [s].
        """
        self._score_intrusions()  # the last steps: scored on the future the episode has
        steps = max(self.steps, 1)
        sampled = self._sampled_pairs
        return {
            "success": outcome == "success",
            "collision": outcome == "collision",
            "timeout": outcome == "timeout",
            "nav_time": nav_time,
            "steps": self.steps,
            "path_length": self.path_length,
            "min_separation": self.min_separation,
            "discomfort_frequency": self.discomfort_steps / steps,
            "intrusion_ratio": self.intrusion_steps / steps,
            "forecast_intrusion_ratio": self.forecast_intrusion_steps / steps,
            "forecast_ade": self.ade if self.pairs_scored else None,
            "forecast_fde": self.fde if self.pairs_scored else None,
            "forecast_min_ade": self._min_ade_sum / sampled if sampled else None,
            "forecast_min_fde": self._min_fde_sum / sampled if sampled else None,
            "forecasts_scored": self.forecasts_scored,
            "forecast_pairs_scored": self.pairs_scored,
            **self._split_summary(),
        }

    def _split_summary(self) -> dict[str, list[Any]]:
        """Pairs and mean ADE/FDE [m] per frames of history seen 1..8 (None where no pair)."""
        pairs = self._seen_pairs[1:]
        with np.errstate(invalid="ignore", divide="ignore"):
            ade = self._seen_ade_sum[1:] / pairs
            fde = self._seen_fde_sum[1:] / pairs
        return {
            SPLIT_KEYS[0]: [int(n) for n in pairs],
            SPLIT_KEYS[1]: [float(v) if n else None for v, n in zip(ade, pairs, strict=True)],
            SPLIT_KEYS[2]: [float(v) if n else None for v, n in zip(fde, pairs, strict=True)],
        }


#: Keys of the split by frames of history seen in an episode summary: lists of 8 (index k - 1).
SPLIT_KEYS = (
    "forecast_pairs_by_frames_seen",
    "forecast_ade_by_frames_seen",
    "forecast_fde_by_frames_seen",
)


def frames_seen(present: np.ndarray) -> np.ndarray:
    """Frames of history seen: int [H], the frames of each one's current walk in ``present``.

    ``present`` is bool [T, H]; frames before a pedestrian's last absence do not count (it left
    and re-entered, see :func:`~crowdnav_geo.envs.forecasting.current_presence`).
    """
    present = np.asarray(present, dtype=bool)
    frames = present.shape[0]
    if present.all():  # everyone seen in every frame (the common case)
        return np.full(present.shape[1:], frames, dtype=np.intp)
    # the frames after the last absence are the trailing run of True (argmin: its first False)
    latest_first = present[::-1]
    return np.where(latest_first.all(axis=0), frames, latest_first.argmin(axis=0))


def split_by_frames_seen(episodes: Iterable[Mapping[str, Any]]) -> dict[int, dict[str, float]]:
    """Online mean-forecast ADE/FDE split by frames of history seen, pooled over episodes.

    Args:
        episodes: Episode summaries (``info["episode_metrics"]``, see
            :meth:`EpisodeMetrics.summary`).

    Returns:
        ``{k: {"pairs": n, "ade": m, "fde": m}}`` for k = 1..8 frames seen, plus ``0`` for all
        of them together; ADE/FDE are pair-weighted (NaN where no pair was scored).
    """
    pairs = np.zeros(OBS_FRAMES)
    ade_sum, fde_sum = np.zeros(OBS_FRAMES), np.zeros(OBS_FRAMES)
    for episode in episodes:
        counts = np.asarray(episode[SPLIT_KEYS[0]], dtype=np.float64)
        ade = np.array([0.0 if v is None else v for v in episode[SPLIT_KEYS[1]]])
        fde = np.array([0.0 if v is None else v for v in episode[SPLIT_KEYS[2]]])
        pairs += counts
        ade_sum += counts * ade
        fde_sum += counts * fde
    split: dict[int, dict[str, float]] = {}
    for k, (n, a, f) in enumerate(
        [(pairs.sum(), ade_sum.sum(), fde_sum.sum()), *zip(pairs, ade_sum, fde_sum, strict=True)]
    ):
        split[k] = {
            "pairs": float(n),
            "ade": float(a / n) if n else math.nan,
            "fde": float(f / n) if n else math.nan,
        }
    return split


def frames_seen_table(rows: Mapping[str, Mapping[int, Mapping[str, float]]]) -> str:
    """A markdown table of :func:`split_by_frames_seen` results, one row per label.

    Each cell is ``ADE / FDE`` [m]. A last row gives the scored pairs per column (and their share)
    when every row scored the same pairs; otherwise each row is followed by its own pairs row.
    """
    columns = [*range(1, OBS_FRAMES + 1), 0]
    names = [f"{k} frame{'s' if k > 1 else ''}" for k in columns[:-1]]
    lines = ["| Method | " + " | ".join([*names, "All"]) + " |", "|---" * (len(columns) + 1) + "|"]

    def cell(values: Mapping[str, float]) -> str:
        return f"{values['ade']:.3f} / {values['fde']:.3f}" if values["pairs"] else "n/a"

    def pairs_row(label: str, split: Mapping[int, Mapping[str, float]]) -> str:
        total = split[0]["pairs"] or 1.0
        shares = [
            f"{split[k]['pairs']:.0f} ({100 * split[k]['pairs'] / total:.1f} %)" for k in columns
        ]
        return f"| {label} | " + " | ".join(shares) + " |"

    counts = {tuple(split[k]["pairs"] for k in columns) for split in rows.values()}
    for label, split in rows.items():
        lines.append(f"| {label} | " + " | ".join(cell(split[k]) for k in columns) + " |")
        if len(counts) > 1:
            lines.append(pairs_row(f"pairs ({label})", split))
    if len(counts) == 1:
        lines.append(pairs_row("pairs", next(iter(rows.values()))))
    return "\n".join(lines)


def aggregate_episodes(episodes: Iterable[Mapping[str, Any]]) -> dict[str, float]:
    """Aggregate episode summaries CrowdNav-style.

    Success/collision/timeout rates are over all episodes; navigation time and path length over
    successful ones; discomfort frequency, intrusion ratio and minimum separation over all; forecast
    ADE/FDE are pair-weighted over every episode that scored a forecast.
    """
    rows = list(episodes)
    n = len(rows)
    if n == 0:
        raise ValueError("aggregate_episodes needs at least one episode summary")

    def mean(values: list[float]) -> float:
        finite = [v for v in values if v is not None and math.isfinite(v)]
        return float(np.mean(finite)) if finite else math.nan

    successes = [r for r in rows if r["success"]]
    pairs = np.array([r["forecast_pairs_scored"] for r in rows], dtype=np.float64)
    total_pairs = float(pairs.sum())

    def pair_weighted(key: str) -> float:
        values = np.array([math.nan if r[key] is None else r[key] for r in rows], np.float64)
        use = (pairs > 0) & np.isfinite(values)
        return float((values[use] * pairs[use]).sum() / pairs[use].sum()) if use.any() else math.nan

    return {
        "episodes": n,
        "success_rate": len(successes) / n,
        "collision_rate": sum(bool(r["collision"]) for r in rows) / n,
        "timeout_rate": sum(bool(r["timeout"]) for r in rows) / n,
        "nav_time": mean([r["nav_time"] for r in successes]),
        "path_length": mean([r["path_length"] for r in successes]),
        "discomfort_frequency": mean([r["discomfort_frequency"] for r in rows]),
        "intrusion_ratio": mean([r["intrusion_ratio"] for r in rows]),
        "forecast_intrusion_ratio": mean([r.get("forecast_intrusion_ratio", 0.0) for r in rows]),
        "min_separation": mean([r["min_separation"] for r in rows]),
        "forecast_ade": pair_weighted("forecast_ade"),
        "forecast_fde": pair_weighted("forecast_fde"),
        "forecast_min_ade": pair_weighted("forecast_min_ade"),
        "forecast_min_fde": pair_weighted("forecast_min_fde"),
        "forecast_pairs_scored": total_pairs,
    }


def wilson_interval(
    successes: int, trials: int, z: float = 1.959963984540054
) -> tuple[float, float]:
    """Wilson score interval of a success rate (95 % by default).

    Args:
        successes: Episodes that succeeded (or collided, ...), ``0 <= successes <= trials``.
        trials: Episodes run, ``> 0``.
        z: Standard-normal quantile of the two-sided level (1.96 for 95 %).

    Returns:
        ``(low, high)``, both in [0, 1].

    Example:
        >>> [round(v, 3) for v in wilson_interval(388, 500)]
        [0.737, 0.81]
    """
    if trials <= 0 or not 0 <= successes <= trials:
        raise ValueError(
            f"wilson_interval needs 0 <= successes <= trials > 0, got {successes}/{trials}"
        )
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2.0 * trials)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / trials + z * z / (4.0 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Exact two-sided McNemar p-value from the discordant pairs of a paired comparison.

    Args:
        only_a: Paired episodes that ``a`` solved and ``b`` did not.
        only_b: Paired episodes that ``b`` solved and ``a`` did not.

    Returns:
        ``min(1, 2 * P(X <= min(only_a, only_b)))`` for ``X ~ Binomial(only_a + only_b, 1/2)``;
        1.0 without discordant pairs.

    Example:
        >>> round(mcnemar_exact(35, 13), 4)
        0.0021
    """
    if only_a < 0 or only_b < 0:
        raise ValueError(f"mcnemar_exact needs counts >= 0, got {only_a} and {only_b}")
    discordant = only_a + only_b
    if not discordant:
        return 1.0
    tail = sum(math.comb(discordant, k) for k in range(min(only_a, only_b) + 1))
    return min(1.0, 2.0 * tail / 2.0**discordant)


def paired_outcomes(
    a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]], key: str = "success"
) -> tuple[int, int, int, float]:
    """Compare two runs episode by episode (episode ``i`` of both from the same seed).

    Args:
        a: Per-episode summaries of one policy (each with a boolean ``key``).
        b: The other's, over the same seeds in the same order (the shorter sets the count).
        key: The outcome compared (``success``, ``collision``, ...).

    Returns:
        ``(paired episodes, only in a, only in b, exact McNemar p)``.
    """
    count = min(len(a), len(b))
    only_a = sum(1 for x, y in zip(a[:count], b[:count], strict=True) if x[key] and not y[key])
    only_b = sum(1 for x, y in zip(a[:count], b[:count], strict=True) if y[key] and not x[key])
    return count, only_a, only_b, mcnemar_exact(only_a, only_b)


TABLE_COLUMNS = (
    ("success_rate", "Success", "{:.2f}"),
    ("collision_rate", "Collision", "{:.2f}"),
    ("timeout_rate", "Timeout", "{:.2f}"),
    ("nav_time", "Nav. time [s]", "{:.2f}"),
    ("path_length", "Path [m]", "{:.2f}"),
    ("discomfort_frequency", "Disc. freq.", "{:.3f}"),
    ("intrusion_ratio", "Intrusion", "{:.3f}"),
    ("min_separation", "Min sep. [m]", "{:.2f}"),
    ("forecast_ade", "ADE [m]", "{:.3f}"),
    ("forecast_fde", "FDE [m]", "{:.3f}"),
    ("forecast_pairs_scored", "Scored", "{:.0f}"),
)


#: One-line legend of :func:`metrics_table`'s columns, printed under it by the CLI.
TABLE_LEGEND = (
    "Success/Collision/Timeout: share of episodes; Nav. time, Path: means over successful "
    "episodes; Disc. freq.: share of steps with a human closer than the discomfort distance; "
    "Intrusion: share of steps at which the robot stands where a human actually is within the "
    "next 1.25 s (CrowdNav++'s test metric); Min sep.: mean of each episode's "
    "closest clearance; ADE/FDE: mean forecast error over Scored (forecast, pedestrian) pairs."
)


def metrics_table(rows: Mapping[str, Mapping[str, float]]) -> str:
    """A markdown table, one row per label (e.g. planner or forecaster) of aggregated metrics."""
    header = "| Method | " + " | ".join(title for _, title, _ in TABLE_COLUMNS) + " |"
    rule = "|---" * (len(TABLE_COLUMNS) + 1) + "|"
    lines = [header, rule]
    for label, values in rows.items():
        cells = []
        for key, _, fmt in TABLE_COLUMNS:
            value = values.get(key, math.nan)
            cells.append("n/a" if not math.isfinite(value) else fmt.format(value))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def json_ready(values: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of a flat metrics dict with NaN replaced by None (strict JSON has no NaN)."""
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in values.items()}
