"""How human-like are the simulated crowds (social force, ORCA), measured against ETH/UCY.

Speed, nearest-neighbour distance, path curvature and contacts of simulated crowds and of the
recordings, plus forecaster ADE/FDE on simulated crowds.

All statistics are computed the same way on 0.4 s frames (the recordings' rate; the simulator's
history buffer samples at that period):

- speed: ``|p(t+1) - p(t)| / 0.4 s`` for every pedestrian present in both frames;
- nearest-neighbour distance: for every pedestrian in a frame, the centre distance to the closest
  other pedestrian in that frame (frames with at least two people), and its minimum over each
  pedestrian's track;
- curvature: ``|heading change| / step length`` between consecutive steps that are both longer
  than 0.1 m (slower steps are dominated by annotation noise), in 1/m, and the heading change;
- contacts (simulated crowds only): pymunk human-human contacts that begin, per pedestrian and
  minute present (jostling shows as many short contacts).

    python benchmarks/sim_realism.py   # ~1 min; writes crowd_realism.{md,png,json} into --out
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from crowdnav_geo.crowd import CrowdSimulation
from crowdnav_geo.data import RECORDINGS, SCENES, read_trajectories, recording_path
from crowdnav_geo.io import atomic_path, atomic_write_json, atomic_write_text
from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

FRAME_S = 0.4
MIN_STEP_M = 0.1  # [m] steps shorter than this carry no reliable heading

#: the social force as it was before anticipation, the turn-rate limit and walking through goals
HM95 = {"pedestrian_strength": 2.1, "anticipation_strength": 0.0, "max_turn_rate": 0.0}
ORCA = {"behavior": "orca"}

#: label -> (crowd config overrides, episodes, steps per episode)
SIM_CROWDS: dict[str, tuple[dict, int, int]] = {
    "circle 5": ({"scenario": "circle_crossing", "num_humans": 5}, 8, 150),
    "circle 10": ({"scenario": "circle_crossing", "num_humans": 10}, 6, 150),
    "circle 20": ({"scenario": "circle_crossing", "num_humans": 20}, 4, 150),
    "square 20": ({"scenario": "square_crossing", "num_humans": 20}, 4, 150),
    "corridor 20": ({"scenario": "corridor", "num_humans": 20}, 4, 150),
    "doorway 20": ({"scenario": "doorway", "num_humans": 20}, 4, 150),
    "ORCA circle 10": ({**ORCA, "scenario": "circle_crossing", "num_humans": 10}, 6, 150),
    "ORCA circle 20": ({**ORCA, "scenario": "circle_crossing", "num_humans": 20}, 4, 150),
    "ORCA corridor 20": ({**ORCA, "scenario": "corridor", "num_humans": 20}, 4, 150),
    "ORCA doorway 20": ({**ORCA, "scenario": "doorway", "num_humans": 20}, 4, 150),
    "ORCA circle 20, turn at goals": (
        {**ORCA, "scenario": "circle_crossing", "num_humans": 20, "reenter": False},
        4,
        150,
    ),
    # ablations of the social force at 20 humans in circle crossing
    "circle 20, turn at goals": (
        {"scenario": "circle_crossing", "num_humans": 20, "reenter": False},
        4,
        150,
    ),
    "circle 20, no turn-rate limit": (
        {"scenario": "circle_crossing", "num_humans": 20, "social_force": {"max_turn_rate": 0.0}},
        4,
        150,
    ),
    "circle 20, no anticipation": (
        {
            "scenario": "circle_crossing",
            "num_humans": 20,
            "social_force": {"anticipation_strength": 0.0},
        },
        4,
        150,
    ),
    "circle 20, HM95 (before)": (
        {"scenario": "circle_crossing", "num_humans": 20, "reenter": False, "social_force": HM95},
        4,
        150,
    ),
    "doorway 20, no turn-rate limit": (
        {"scenario": "doorway", "num_humans": 20, "social_force": {"max_turn_rate": 0.0}},
        4,
        150,
    ),
    "doorway 20, no anticipation": (
        {"scenario": "doorway", "num_humans": 20, "social_force": {"anticipation_strength": 0.0}},
        4,
        150,
    ),
    "doorway 20, HM95 (before)": (
        {"scenario": "doorway", "num_humans": 20, "social_force": HM95},
        4,
        150,
    ),
}
ABLATION = (", turn at goals", ", no ", "(before)")  # rows left out of the forecaster windows


def frames_from_rows(
    frames: np.ndarray, peds: np.ndarray, xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Dense ``positions [F, P, 2]`` and ``present [F, P]`` on the 10-frame-id grid (no filling)."""
    grid = np.unique(frames)
    grid = np.arange(grid[0], grid[-1] + 1, 10)
    ped_ids, ped_index = np.unique(peds, return_inverse=True)
    frame_index = np.searchsorted(grid, frames)
    keep = grid[np.minimum(frame_index, len(grid) - 1)] == frames
    positions = np.zeros((len(grid), len(ped_ids), 2))
    present = np.zeros((len(grid), len(ped_ids)), bool)
    positions[frame_index[keep], ped_index[keep]] = xy[keep]
    present[frame_index[keep], ped_index[keep]] = True
    return positions, present


def crowd_statistics(positions: np.ndarray, present: np.ndarray) -> dict[str, np.ndarray]:
    """Samples of speed, nearest-neighbour distance, curvature and turning of a crowd.

    Args:
        positions: ``[F, P, 2]`` m on 0.4 s frames.
        present: ``bool [F, P]``.

    Returns:
        speed [m/s], nearest (per frame) and nearest_track (per track) [m], curvature [1/m] and
        turn_deg [deg] sample arrays.
    """
    step = positions[1:] - positions[:-1]
    both = present[1:] & present[:-1]
    length = np.linalg.norm(step, axis=-1)
    speed = length[both] / FRAME_S

    # frame by frame over the present pedestrians only (the recordings hold hundreds of tracks,
    # few of them present at once): nearest [F, P] m, inf where absent or alone
    nearest = np.full(present.shape, np.inf)
    for frame in np.flatnonzero(present.sum(axis=1) >= 2):
        index = np.flatnonzero(present[frame])
        xy = positions[frame, index]
        distance = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        np.fill_diagonal(distance, np.inf)
        nearest[frame, index] = distance.min(axis=1)
    per_frame = nearest[present & np.isfinite(nearest)]
    per_track = nearest.min(axis=0)
    per_track = per_track[np.isfinite(per_track)]

    valid = both[1:] & both[:-1] & (length[1:] > MIN_STEP_M) & (length[:-1] > MIN_STEP_M)
    heading = np.arctan2(step[..., 1], step[..., 0])
    turn = np.abs((heading[1:] - heading[:-1] + np.pi) % (2 * np.pi) - np.pi)
    mean_length = 0.5 * (length[1:] + length[:-1])
    return {
        "speed": speed,
        "nearest": per_frame,
        "nearest_track": per_track,
        "turn_deg": np.degrees(turn[valid]),
        "curvature": (turn / np.maximum(mean_length, 1e-9))[valid],
    }


def merge(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def simulate(
    overrides: dict, episodes: int, steps: int
) -> tuple[dict[str, np.ndarray], list[tuple[np.ndarray, np.ndarray]]]:
    """Statistics of a robot-free simulated crowd, plus its 20-frame windows for forecasting.

    The statistics gain ``contacts_per_min``: human-human contacts begun per pedestrian and minute
    present. Windows are ``(positions [20, H, 2], present [20, H])``.
    """
    parts, windows = [], []
    contacts, minutes = 0, 0.0
    for episode in range(episodes):
        sim = CrowdSimulation({**overrides, "num_robots": 0, "history_frames": steps + 1})
        sim.reset(np.random.default_rng(1000 + episode), num_robots=0)
        for _ in range(steps):
            contacts += sum(c.kind == "human-human" for c in sim.step(np.zeros((0, 2))))
        positions, present = sim.history.last(steps + 1)
        minutes += float(present[1:].sum()) * FRAME_S / 60.0
        parts.append(crowd_statistics(positions, present))
        warm = 10  # skip the first frames
        for start in range(warm, steps + 1 - 20, 10):
            windows.append((positions[start : start + 20], present[start : start + 20]))
    stats = merge(parts)
    stats["contacts_per_min"] = np.array([contacts / max(minutes, 1e-9)])
    return stats, windows


def dataset_statistics(data_root: str | None) -> dict[str, dict[str, np.ndarray]]:
    by_scene: dict[str, dict[str, np.ndarray]] = {}
    parts_all = []
    for scene, recordings in SCENES.items():
        parts = []
        for recording in recordings:
            rows = read_trajectories(recording_path(recording, "all_data", data_root))
            parts.append(crowd_statistics(*frames_from_rows(rows.frames, rows.peds, rows.xy)))
        by_scene[scene] = merge(parts)
        parts_all += parts
    rest = [r for r in RECORDINGS if not any(r in v for v in SCENES.values())]
    for recording in rest:  # zara03, uni_examples: in the total only
        rows = read_trajectories(recording_path(recording, "all_data", data_root))
        parts_all.append(crowd_statistics(*frames_from_rows(rows.frames, rows.peds, rows.xy)))
    by_scene["ETH/UCY (all 8)"] = merge(parts_all)
    return by_scene


def summary(stats: dict[str, np.ndarray]) -> dict[str, float]:
    speed, nearest = stats["speed"], stats["nearest"]
    moving = speed[speed > 0.2]
    return {
        "speed_mean": float(speed.mean()),
        "speed_p10": float(np.percentile(speed, 10)),
        "speed_p50": float(np.median(speed)),
        "speed_p90": float(np.percentile(speed, 90)),
        "moving_speed_mean": float(moving.mean()) if len(moving) else float("nan"),
        "standing_share": float((speed <= 0.2).mean()),
        "nearest_p5": float(np.percentile(nearest, 5)),
        "nearest_p50": float(np.median(nearest)),
        "below_0p6_share": float((nearest < 0.6).mean()),
        "track_min_p50": float(np.median(stats["nearest_track"])),
        "turn_deg_mean": float(stats["turn_deg"].mean()),
        "curvature_p50": float(np.median(stats["curvature"])),
        "curvature_p90": float(np.percentile(stats["curvature"], 90)),
        "contacts_per_min": float(stats["contacts_per_min"][0])
        if "contacts_per_min" in stats
        else float("nan"),
        "samples": len(speed),
    }


def forecaster_errors(
    windows: list[tuple[np.ndarray, np.ndarray]],
) -> dict[str, dict[str, float] | str]:
    """ADE/FDE [m] of the library forecasters on simulated 8+12-frame windows.

    Only pedestrians present in all 20 frames of a window are forecast and scored (the others
    are masked out and zeroed); windows must share their number of pedestrians.
    """
    try:
        import torch

        torch.set_num_threads(1)
        from crowdnav_geo.forecast import available_forecasters, make_forecaster
    except Exception as error:  # the forecaster is optional for this benchmark
        return {"error": f"forecaster unavailable: {error}"}
    mask = np.stack([present.all(axis=0) for _, present in windows])  # [W, N]
    tracks = np.stack([positions for positions, _ in windows]) * mask[:, None, :, None]
    history = tracks[:, :8].astype(np.float32)
    future = tracks[:, 8:].astype(np.float32)
    out: dict[str, dict[str, float] | str] = {}
    for name in ("constant_velocity", "gnn"):
        if name not in available_forecasters():
            out[name] = "not registered"
            continue
        try:
            forecaster = make_forecaster(name)
            mean = np.concatenate(
                [
                    forecaster.predict(history[i : i + 64], mask[i : i + 64]).mean
                    for i in range(0, len(history), 64)
                ]
            )
        except Exception as error:
            out[name] = f"failed: {error}"
            continue
        err = np.linalg.norm(mean - future, axis=-1)  # [W, 12, N]
        scored = np.broadcast_to(mask[:, None, :], err.shape)
        out[name] = {
            "ade": float(err[scored].mean()),
            "fde": float(err[:, -1][mask].mean()),
            "windows": len(history),
            "pedestrians": int(mask.sum()),
        }
    return out


def pooled_forecaster_errors(
    windows: list[tuple[np.ndarray, np.ndarray]],
) -> dict[str, dict[str, float] | str]:
    """:func:`forecaster_errors` over windows of any crowd size, pooled per scored pedestrian."""
    by_size: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    for window in windows:
        by_size.setdefault(window[0].shape[1], []).append(window)
    per_size = [forecaster_errors(ws) for ws in by_size.values()]
    pooled: dict[str, dict[str, float] | str] = {}
    for name in ("constant_velocity", "gnn"):
        results = [r[name] for r in per_size if isinstance(r.get(name), dict)]
        numbers = [r for r in results if isinstance(r, dict)]
        if not numbers:
            pooled[name] = str(per_size[0].get(name, "n/a")) if per_size else "n/a"
            continue
        count = sum(r["pedestrians"] for r in numbers)
        pooled[name] = {
            "ade": sum(r["pedestrians"] * r["ade"] for r in numbers) / max(count, 1),
            "fde": sum(r["pedestrians"] * r["fde"] for r in numbers) / max(count, 1),
            "windows": sum(r["windows"] for r in numbers),
            "pedestrians": count,
        }
    return pooled


def plot(
    data: dict[str, dict[str, np.ndarray]], sims: dict[str, dict[str, np.ndarray]], path: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    shown = ("circle 5", "circle 20", "ORCA circle 20", "circle 20, HM95 (before)", "doorway 20")
    curves = {"ETH/UCY (all 8)": data["ETH/UCY (all 8)"], **{k: sims[k] for k in shown}}
    styles = {"ETH/UCY (all 8)": {"color": "black", "linewidth": 2.5}}
    panels = (
        ("speed", "speed [m/s]", np.linspace(0, 2.5, 51)),
        ("nearest", "nearest-neighbour distance [m]", np.linspace(0, 4, 41)),
        ("curvature", "path curvature [1/m] (steps > 0.1 m)", np.logspace(-2, 1.5, 36)),
    )
    for axis, (key, label, bins) in zip(axes, panels, strict=True):
        for name, stats in curves.items():
            values = stats[key]
            density, edges = np.histogram(values, bins=bins, density=True)
            centres = 0.5 * (edges[1:] + edges[:-1])
            axis.plot(centres, density, label=name, **styles.get(name, {"linewidth": 1.3}))
        axis.set_xlabel(label)
        axis.set_ylabel("density")
        if key == "curvature":
            axis.set_xscale("log")
        if key == "nearest":
            axis.axvline(0.6, color="grey", linestyle=":", linewidth=1)
    axes[0].legend(fontsize=8)
    figure.suptitle("Simulated crowds (pymunk; social force, ORCA) vs ETH/UCY, 0.4 s frames")
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=110, format="png")
    plt.close(figure)


def findings(data: dict, sims: dict) -> list[str]:
    """Plain-language reading of the table (numbers filled in from this run)."""
    d = summary(data["ETH/UCY (all 8)"])
    s = {name: summary(stats) for name, stats in sims.items()}
    c20, o20, before = s["circle 20"], s["ORCA circle 20"], s["circle 20, HM95 (before)"]
    turn_back, orca_back = s["circle 20, turn at goals"], s["ORCA circle 20, turn at goals"]
    free_turn, no_anticipation = s["circle 20, no turn-rate limit"], s["circle 20, no anticipation"]
    door, door_before = s["doorway 20"], s["doorway 20, HM95 (before)"]
    door_free, door_plain = s["doorway 20, no turn-rate limit"], s["doorway 20, no anticipation"]
    o_door = s["ORCA doorway 20"]
    main_open = [k for k in s if not any(a in k for a in ABLATION) and "doorway" not in k]
    standing = [100 * v["standing_share"] for k, v in s.items() if k in main_open]
    target = "meets" if c20["turn_deg_mean"] <= 8.0 else "misses"
    return [
        "## Findings",
        "",
        f"- **Turning.** The social force at 20 humans in circle crossing turns"
        f" {c20['turn_deg_mean']:.1f} deg per 0.4 s step ({target} the 8 deg target; ETH/UCY"
        f" {d['turn_deg_mean']:.1f}), down from {before['turn_deg_mean']:.1f} for HM95 as it was"
        " (turning round at the goal). Three changes, each measured by leaving it out:"
        f" walking through the goal and re-entering ({turn_back['turn_deg_mean']:.1f} deg/step"
        f" when they turn round at the goal instead), the time-to-collision anticipation"
        f" ({no_anticipation['turn_deg_mean']:.1f} without) and the 60 deg/s turn-rate limit"
        f" ({free_turn['turn_deg_mean']:.1f} without). ORCA turns {o20['turn_deg_mean']:.1f}"
        f" deg/step ({orca_back['turn_deg_mean']:.1f} turning round at goals: it slows down"
        " before a goal, and steps under 0.1 m carry no heading).",
        f"- **Jostling.** Contacts between pedestrians fell from"
        f" {before['contacts_per_min']:.2f} to {c20['contacts_per_min']:.2f} per pedestrian and"
        f" minute at 20 humans in circle crossing (ORCA {o20['contacts_per_min']:.2f}), and in the"
        f" doorway from {door_before['contacts_per_min']:.2f} to {door['contacts_per_min']:.2f}.",
        f"- **Doorway (a loss).** The anticipating, turn-limited crowd jams the 1.6 m door:"
        f" {100 * door['standing_share']:.0f}% of samples stand (HM95"
        f" {100 * door_before['standing_share']:.0f}%, ORCA {100 * o_door['standing_share']:.0f}%)."
        f" Without the turn-rate limit {100 * door_free['standing_share']:.0f}% stand at"
        f" {door_free['turn_deg_mean']:.0f} deg/step; without anticipation"
        f" {100 * door_plain['standing_share']:.0f}% at {door_plain['turn_deg_mean']:.0f}"
        f" deg/step and {door_plain['contacts_per_min']:.2f} contacts per minute. HM95 flows by"
        f" pushing ({door_before['turn_deg_mean']:.0f} deg/step,"
        f" {door_before['contacts_per_min']:.2f} contacts per minute).",
        "- **Speed.** The mean of moving samples is"
        f" {c20['moving_speed_mean']:.2f} m/s (social force, circle 20) and"
        f" {o20['moving_speed_mean']:.2f} m/s (ORCA, whose v_pref is 1 m/s) against"
        f" {d['moving_speed_mean']:.2f} m/s in ETH/UCY. The recordings have many more standing"
        f" samples ({100 * d['standing_share']:.0f}% below 0.2 m/s, people waiting or talking)"
        f" than the simulated open scenes, whose pedestrians always have a goal"
        f" ({min(standing):.0f}-{max(standing):.0f}%; the jammed doorway is the exception).",
        "- **Distance.** Simulated pedestrians keep farther apart than real ones: median nearest"
        f" neighbour {c20['nearest_p50']:.2f} m (social force, circle 20) and"
        f" {o20['nearest_p50']:.2f} m (ORCA) vs {d['nearest_p50']:.2f} m, and"
        f" {100 * c20['below_0p6_share']:.1f}% and {100 * o20['below_0p6_share']:.1f}% vs"
        f" {100 * d['below_0p6_share']:.1f}% of samples closer than 0.6 m. The recordings' close"
        " tail is mostly groups walking side by side, which neither model has.",
        "- **Tracks.** A pedestrian that walks through its goal leaves"
        " `layout.exit_margin` (1.5 m) beyond the scene's edge, is away for at least one frame"
        " and comes back in as a new track 1.5 m outside, so tracks are finite, as in the"
        " recordings, and fewer pedestrians are present for a whole 20-frame forecast window.",
        "",
    ]


def markdown(
    data: dict, sims: dict, forecasts: dict[str, dict[str, dict[str, float] | str]], elapsed: float
) -> str:
    def row(name: str, s: dict[str, float]) -> str:
        contacts = "" if np.isnan(s["contacts_per_min"]) else f"{s['contacts_per_min']:.2f}"
        return (
            f"| {name} | {s['speed_mean']:.2f} | {s['speed_p10']:.2f} / {s['speed_p50']:.2f} / "
            f"{s['speed_p90']:.2f} | {s['moving_speed_mean']:.2f} "
            f"| {100 * s['standing_share']:.0f}% | {s['nearest_p5']:.2f} "
            f"| {s['nearest_p50']:.2f} | {100 * s['below_0p6_share']:.1f}% "
            f"| {s['track_min_p50']:.2f} | {s['turn_deg_mean']:.1f} | {s['curvature_p50']:.2f} "
            f"| {contacts} | {s['samples']:,} |"
        )

    lines = [
        "# Crowd realism: simulated crowds (social force, ORCA) vs ETH/UCY",
        "",
        "Produced by `python benchmarks/sim_realism.py --out docs/results` "
        f"({elapsed:.0f} s); numbers in `crowd_realism.json`.",
        "",
        "Simulated crowds have no robot and the default `CrowdConfig` (social force: HM95 with",
        "time-to-collision anticipation and a 60 deg/s turn-rate limit; body radius 0.3 m; a",
        "burn-in of 3.2 s before the first frame; arrivals walk through their goal, leave the",
        "scene and come back in as new tracks, except in the closed doorway, where they turn",
        "towards a new goal);",
        "rows marked ORCA use `behavior: orca` with CrowdNav's constants. `(before)` rows are the",
        "social force as it was: HM95's constants, no anticipation, no turn-rate limit, turning",
        "round at the goal. Crowds are sampled at the 0.4 s frame period from the simulator's",
        "history buffer. ETH/UCY: every annotated frame of the `all_data` files.",
        "",
        "Columns: speed mean and 10th/50th/90th percentile [m/s]; mean of samples faster than",
        "0.2 m/s; share of samples slower than 0.2 m/s; nearest-neighbour centre distance per",
        "pedestrian and frame, 5th percentile and median [m], and the share closer than 0.6 m (two",
        "0.3 m bodies touching); median over tracks of each track's closest approach [m]; mean",
        "heading change per 0.4 s step [deg] and median curvature [1/m] of steps over 0.1 m;",
        "human-human contacts begun per pedestrian and minute.",
        "",
        "| crowd | speed mean | speed p10 / p50 / p90 | moving mean | standing | NN p5 | NN p50 "
        "| NN < 0.6 m | track min p50 | turn [deg/step] | curvature p50 | contacts [/min] "
        "| samples |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    lines += [row(name, summary(stats)) for name, stats in data.items()]
    lines += [row(f"sim: {name}", summary(stats)) for name, stats in sims.items()]
    lines += ["", "![distributions](crowd_realism.png)", ""]
    lines += findings(data, sims)
    lines += ["## Forecasters on simulated crowds", ""]
    lines += [
        "Mean-forecast ADE/FDE [m] over 12 frames (4.8 s) after 8 observed frames, on 20-frame",
        "windows (every 10 frames after the first 10) of the simulated crowds above without the",
        "ablation rows, scoring the pedestrians present in all 20 frames of a window.",
        "",
        "| crowds | forecaster | ADE | FDE | windows | pedestrians |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for group, results in forecasts.items():
        for name, value in results.items():
            if isinstance(value, dict) and "ade" in value:
                lines.append(
                    f"| {group} | {name} | {value['ade']:.3f} | {value['fde']:.3f} "
                    f"| {value['windows']:.0f} | {value['pedestrians']:.0f} |"
                )
            else:
                lines.append(f"| {group} | {name} | {value} | | | |")
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument(
        "--data-root",
        default=None,
        help="ETH/UCY folder (default: $CROWDGEO_DATA, else the cache)",
    )
    return parser


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out)
    started = time.perf_counter()
    data = dataset_statistics(args.data_root)
    sims: dict[str, dict[str, np.ndarray]] = {}
    windows: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {"social force": [], "ORCA": []}
    for name, (overrides, episodes, steps) in SIM_CROWDS.items():
        stats, crowd_windows = simulate(overrides, episodes, steps)
        sims[name] = stats
        if not any(a in name for a in ABLATION):
            windows["ORCA" if name.startswith("ORCA") else "social force"] += crowd_windows
        print(name, {k: round(v, 3) for k, v in summary(stats).items()}, flush=True)
    for name, stats in data.items():
        print(name, {k: round(v, 3) for k, v in summary(stats).items()}, flush=True)
    forecasts = {group: pooled_forecaster_errors(ws) for group, ws in windows.items()}
    print(forecasts)
    elapsed = time.perf_counter() - started
    plot(data, sims, out / "crowd_realism.png")
    atomic_write_text(out / "crowd_realism.md", markdown(data, sims, forecasts, elapsed))
    atomic_write_json(
        out / "crowd_realism.json",
        {
            "command": command_line("benchmarks/sim_realism.py"),
            "dataset": {k: summary(v) for k, v in data.items()},
            "simulated": {k: summary(v) for k, v in sims.items()},
            "forecasters": forecasts,
        },
    )
    print(f"wrote {out / 'crowd_realism.md'}")


if __name__ == "__main__":
    run_script(main)
