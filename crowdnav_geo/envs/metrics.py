"""Episode metrics for the robot and the forecasts, and a CrowdNav-style aggregation table.

Forecast quality is scored online: each forecast (made at a forecaster frame, 0.4 s apart) is kept
until its 12-frame horizon has passed, then compared with the positions the pedestrians actually
took. A pedestrian counts in a forecast when it was forecast and present in all 12 future frames.
ADE is the mean over the 12 frames of the Euclidean error [m], FDE the error at the 12th frame;
both are averaged over every scored (forecast, pedestrian) pair. With sampling on, minADE/minFDE
take the best of the K samples per pair (best-of-K, as in Social GAN). Forecasts whose horizon
runs past the end of the episode are not scored.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from crowdnav_geo.envs.config import PRED_FRAMES
from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.envs.state import CrowdState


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
        self._pending: deque[tuple[int, HumanForecast]] = deque()
        # ring buffers of the last 12 true frames; frame g (1-based) lives in slot (g - 1) % 12
        self._truth: np.ndarray | None = None  # [12, H, 2] m
        self._truth_present: np.ndarray | None = None  # bool [12, H]
        self._frame = 0
        self.forecasts_scored = 0
        self.pairs_scored = 0
        self._ade_sum = 0.0
        self._fde_sum = 0.0
        self._min_ade_sum = 0.0
        self._min_fde_sum = 0.0
        self._sampled_pairs = 0

    def record_step(self, previous: CrowdState, state: CrowdState, intruded: bool) -> None:
        """Add one control step that moved the robot from ``previous`` to ``state``."""
        self.steps += 1
        dx, dy = state.robot_position - previous.robot_position
        self.path_length += math.hypot(dx, dy)
        clearance = state.min_clearance
        self.min_separation = min(self.min_separation, clearance)
        if clearance < self.discomfort_distance:
            self.discomfort_steps += 1
        if intruded:
            self.intrusion_steps += 1

    def record_frame(self, positions: np.ndarray, present: np.ndarray) -> None:
        """Add the true positions [H, 2] m at a new forecaster frame; score due forecasts."""
        if not self._pending:  # a forecast made from now on is scored on later frames only
            self._frame += 1
            return
        if self._truth is None or self._truth.shape[1] != len(present):
            self._truth = np.zeros((PRED_FRAMES, len(present), 2))
            self._truth_present = np.zeros((PRED_FRAMES, len(present)), dtype=bool)
        assert self._truth_present is not None
        slot = self._frame % PRED_FRAMES
        self._truth[slot] = positions
        self._truth_present[slot] = present
        self._frame += 1
        while self._pending and self._pending[0][0] + PRED_FRAMES <= self._frame:
            made_at, forecast = self._pending.popleft()
            self._score(forecast, made_at)

    def record_forecast(self, forecast: HumanForecast) -> None:
        """Keep a forecast made at the current frame until its horizon has passed."""
        if forecast.mask.any():
            self._pending.append((self._frame, forecast))

    def _score(self, forecast: HumanForecast, made_at: int) -> None:
        """Score a forecast made at frame ``made_at`` against frames made_at + 1 .. made_at + 12."""
        assert self._truth is not None and self._truth_present is not None
        slots = (made_at + np.arange(PRED_FRAMES)) % PRED_FRAMES
        valid = forecast.mask & self._truth_present[slots].all(axis=0)
        if not valid.any():
            return
        truth = self._truth[slots][:, valid]  # [12, M, 2]
        gap = forecast.mean[:, valid] - truth
        errors = np.sqrt(np.einsum("kmi,kmi->km", gap, gap))  # [12, M]
        self.forecasts_scored += 1
        self.pairs_scored += int(valid.sum())
        self._ade_sum += float(errors.mean(axis=0).sum())
        self._fde_sum += float(errors[-1].sum())
        if forecast.samples is not None:
            sample_errors = np.linalg.norm(
                forecast.samples[:, :, valid] - truth[None], axis=-1
            )  # [S, 12, M]
            self._min_ade_sum += float(sample_errors.mean(axis=1).min(axis=0).sum())
            self._min_fde_sum += float(sample_errors[:, -1].min(axis=0).sum())
            self._sampled_pairs += int(valid.sum())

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
            "forecast_ade": self.ade if self.pairs_scored else None,
            "forecast_fde": self.fde if self.pairs_scored else None,
            "forecast_min_ade": self._min_ade_sum / sampled if sampled else None,
            "forecast_min_fde": self._min_fde_sum / sampled if sampled else None,
            "forecasts_scored": self.forecasts_scored,
            "forecast_pairs_scored": self.pairs_scored,
        }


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
    "Intrusion: share of steps inside a forecast human disc; Min sep.: mean of each episode's "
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
