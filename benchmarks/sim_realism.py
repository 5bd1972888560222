"""How human-like is the social-force crowd, measured against the ETH/UCY recordings.

Speed, nearest-neighbour distance and path curvature of simulated crowds and of the recordings,
plus forecaster ADE/FDE on simulated crowds.

All statistics are computed the same way on 0.4 s frames (the recordings' rate; the simulator's
history buffer samples at that period):

- speed: ``|p(t+1) - p(t)| / 0.4 s`` for every pedestrian present in both frames;
- nearest-neighbour distance: for every pedestrian in a frame, the centre distance to the closest
  other pedestrian in that frame (frames with at least two people), and its minimum over each
  pedestrian's track;
- curvature: ``|heading change| / step length`` between consecutive steps that are both longer
  than 0.1 m (slower steps are dominated by annotation noise), in 1/m, and the heading change.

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

#: label -> (crowd config overrides, episodes, steps per episode)
SIM_CROWDS: dict[str, tuple[dict, int, int]] = {
    "circle 5": ({"scenario": "circle_crossing", "num_humans": 5}, 8, 150),
    "circle 20": ({"scenario": "circle_crossing", "num_humans": 20}, 4, 150),
    "circle 20, HM95 points": (
        {
            "scenario": "circle_crossing",
            "num_humans": 20,
            "social_force": {"use_body_radii": False},
        },
        4,
        150,
    ),
    "circle 20, HM95 step 2 s": (
        {"scenario": "circle_crossing", "num_humans": 20, "social_force": {"step_time": 2.0}},
        4,
        150,
    ),
    "square 20": ({"scenario": "square_crossing", "num_humans": 20}, 4, 150),
    "corridor 20": ({"scenario": "corridor", "num_humans": 20}, 4, 150),
    "doorway 20": ({"scenario": "doorway", "num_humans": 20}, 4, 150),
}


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

    distance = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    pair = present[:, :, None] & present[:, None, :]
    pair &= ~np.eye(present.shape[1], dtype=bool)[None]
    distance = np.where(pair, distance, np.inf)
    nearest = distance.min(axis=2)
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


def simulate(overrides: dict, episodes: int, steps: int) -> tuple[dict[str, np.ndarray], list]:
    """Statistics of a robot-free simulated crowd, plus its 20-frame windows for forecasting."""
    parts, windows = [], []
    for episode in range(episodes):
        sim = CrowdSimulation({**overrides, "num_robots": 0, "history_frames": steps + 1})
        sim.reset(np.random.default_rng(1000 + episode), num_robots=0)
        for _ in range(steps):
            sim.step(np.zeros((0, 2)))
        positions, present = sim.history.last(steps + 1)
        parts.append(crowd_statistics(positions, present))
        warm = 10  # skip the spawn, where everyone starts from rest
        for start in range(warm, steps + 1 - 20, 10):
            windows.append(positions[start : start + 20])
    return merge(parts), windows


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
        "samples": len(speed),
    }


def forecaster_errors(windows: list[np.ndarray]) -> dict[str, dict[str, float] | str]:
    """ADE/FDE [m] of the library forecasters on simulated 8+12-frame windows."""
    try:
        import torch

        torch.set_num_threads(1)
        from crowdnav_geo.forecast import available_forecasters, make_forecaster
    except Exception as error:  # the forecaster is optional for this benchmark
        return {"error": f"forecaster unavailable: {error}"}
    history = np.stack([w[:8] for w in windows]).astype(np.float32)
    future = np.stack([w[8:] for w in windows]).astype(np.float32)
    mask = np.ones((len(history), history.shape[2]), bool)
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
        out[name] = {
            "ade": float(err.mean()),
            "fde": float(err[:, -1].mean()),
            "windows": len(history),
        }
    return out


def plot(
    data: dict[str, dict[str, np.ndarray]], sims: dict[str, dict[str, np.ndarray]], path: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    curves = {"ETH/UCY (all 8)": data["ETH/UCY (all 8)"], **sims}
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
    figure.suptitle("Social-force crowds (pymunk, HM95) vs ETH/UCY, 0.4 s frames")
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=110, format="png")
    plt.close(figure)


def findings(data: dict, sims: dict) -> list[str]:
    """Plain-language reading of the table (numbers filled in from this run)."""
    d = summary(data["ETH/UCY (all 8)"])
    c5, c20 = summary(sims["circle 5"]), summary(sims["circle 20"])
    points = summary(sims["circle 20, HM95 points"])
    long_step = summary(sims["circle 20, HM95 step 2 s"])
    door = summary(sims["doorway 20"])
    turns = [summary(v)["turn_deg_mean"] for k, v in sims.items() if "HM95" not in k]
    standing = [100 * summary(v)["standing_share"] for k, v in sims.items() if "HM95" not in k]
    return [
        "## Findings",
        "",
        "- **Speed.** Walking speeds match: the mean of moving samples is"
        f" {c5['moving_speed_mean']:.2f}"
        f" (circle 5) and {c20['moving_speed_mean']:.2f} m/s (circle 20) against "
        f"{d['moving_speed_mean']:.2f} m/s in ETH/UCY. The recordings have many more standing"
        f" samples ({100 * d['standing_share']:.0f}% below 0.2 m/s, people waiting or talking)"
        f" than the simulated crowds, whose pedestrians always have a goal"
        f" ({min(standing):.0f}-{max(standing):.0f}%).",
        "- **Distance.** With body radii the social force keeps people farther apart than real"
        f" ones: median nearest neighbour {c20['nearest_p50']:.2f} m (circle 20) vs"
        f" {d['nearest_p50']:.2f} m, and {100 * c20['below_0p6_share']:.1f}% vs"
        f" {100 * d['below_0p6_share']:.1f}% of samples"
        " closer than 0.6 m. The recordings' close tail is mostly groups walking side by side,"
        " which HM95 has no term for. HM95's original point pedestrians"
        f" (`use_body_radii=False`) reproduce that share ({100 * points['below_0p6_share']:.0f}%)"
        f" but only by pressing bodies into contact (5th percentile {points['nearest_p5']:.2f} m,"
        " at the 0.6 m contact distance).",
        f"- **Curvature.** Simulated paths turn far more: {min(turns):.0f}-{max(turns):.0f} deg per"
        f" 0.4 s step against {d['turn_deg_mean']:.1f}, median curvature {c5['curvature_p50']:.2f}"
        f"-{door['curvature_p50']:.2f} 1/m against {d['curvature_p50']:.2f}."
        " Part of it is the scenarios (everybody crosses the centre; arrivals turn back with a new"
        " goal; the doorway jams); part is the model's jostling in contact. The sparse circle-5"
        " crowd is closest to the data (its curvature density overlays ETH/UCY's below 0.3 1/m).",
        f"- **Ellipse step.** HM95's 2 s step in the elliptical potential gave more turning"
        f" ({long_step['turn_deg_mean']:.0f} vs {c20['turn_deg_mean']:.0f} deg/step) and more close"
        f" approaches ({100 * long_step['below_0p6_share']:.1f}% vs"
        f" {100 * c20['below_0p6_share']:.1f}%) than the 0.4 s used by default.",
        "",
    ]


def markdown(data: dict, sims: dict, forecasts: dict, elapsed: float) -> str:
    def row(name: str, s: dict[str, float]) -> str:
        return (
            f"| {name} | {s['speed_mean']:.2f} | {s['speed_p10']:.2f} / {s['speed_p50']:.2f} / "
            f"{s['speed_p90']:.2f} | {s['moving_speed_mean']:.2f} "
            f"| {100 * s['standing_share']:.0f}% | {s['nearest_p5']:.2f} "
            f"| {s['nearest_p50']:.2f} | {100 * s['below_0p6_share']:.1f}% "
            f"| {s['track_min_p50']:.2f} | {s['turn_deg_mean']:.1f} | {s['curvature_p50']:.2f} "
            f"| {s['samples']:,} |"
        )

    lines = [
        "# Crowd realism: social-force crowds vs ETH/UCY",
        "",
        "Produced by `python benchmarks/sim_realism.py` "
        f"({elapsed:.0f} s); numbers in `crowd_realism.json`.",
        "",
        "Simulated crowds have no robot, default `CrowdConfig` (HM95 constants, body radius 0.3 m,",
        "pedestrians get a new goal on arrival) and are sampled at the 0.4 s frame period from the",
        "simulator's history buffer; the first frames (standing start) are included in the speed",
        "statistics. ETH/UCY: every annotated frame of the `all_data` files.",
        "",
        "Columns: speed mean and 10th/50th/90th percentile [m/s]; mean of samples faster than",
        "0.2 m/s; share of samples slower than 0.2 m/s; nearest-neighbour centre distance per",
        "pedestrian and frame, 5th percentile and median [m], and the share closer than 0.6 m (two",
        "0.3 m bodies touching); median over tracks of each track's closest approach [m]; mean",
        "heading change per 0.4 s step [deg] and median curvature [1/m] of steps over 0.1 m.",
        "",
        "| crowd | speed mean | speed p10 / p50 / p90 | moving mean | standing | NN p5 | NN p50 "
        "| NN < 0.6 m | track min p50 | turn [deg/step] | curvature p50 | samples |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    lines += [row(name, summary(stats)) for name, stats in data.items()]
    lines += [row(f"sim: {name}", summary(stats)) for name, stats in sims.items()]
    lines += ["", "![distributions](crowd_realism.png)", ""]
    lines += findings(data, sims)
    lines += ["## Forecasters on simulated crowds", ""]
    lines += [
        "ADE/FDE [m] over 12 frames (4.8 s) after 8 observed frames, on 20-frame windows of the",
        "simulated crowds above (all pedestrians, every 10 frames after the first 10).",
        "",
        "| forecaster | ADE | FDE | windows |",
        "|---|---:|---:|---:|",
    ]
    for name, value in forecasts.items():
        if isinstance(value, dict) and "ade" in value:
            lines.append(
                f"| {name} | {value['ade']:.3f} | {value['fde']:.3f} | {value['windows']} |"
            )
        else:
            lines.append(f"| {name} | {value} | | |")
    cv, gnn = forecasts.get("constant_velocity"), forecasts.get("gnn")
    if isinstance(cv, dict) and isinstance(gnn, dict):
        better = "lower" if gnn["ade"] < cv["ade"] else "not lower"
        lines += [
            "",
            "Both are far above typical ETH/UCY errors: simulated pedestrians reverse at their",
            "goals and cross in the middle of the scene, which an extrapolation of 8 frames cannot",
            f"foresee. The GNN's ADE is {better} than constant velocity's here.",
        ]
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
    all_windows: list[np.ndarray] = []
    for name, (overrides, episodes, steps) in SIM_CROWDS.items():
        stats, windows = simulate(overrides, episodes, steps)
        sims[name] = stats
        if "HM95" not in name:
            all_windows += windows
        print(name, {k: round(v, 3) for k, v in summary(stats).items()}, flush=True)
    for name, stats in data.items():
        print(name, {k: round(v, 3) for k, v in summary(stats).items()}, flush=True)
    by_size: dict[int, list[np.ndarray]] = {}
    for window in all_windows:
        by_size.setdefault(window.shape[1], []).append(window)
    forecasts: dict[str, dict[str, float] | str] = {}
    per_size = {size: forecaster_errors(ws) for size, ws in by_size.items()}
    for name in ("constant_velocity", "gnn"):
        results = [r[name] for r in per_size.values() if isinstance(r.get(name), dict)]
        if results:
            total = sum(r["windows"] * r["ade"] for r in results)  # type: ignore[index]
            total_f = sum(r["windows"] * r["fde"] for r in results)  # type: ignore[index]
            count = sum(r["windows"] for r in results)  # type: ignore[index]
            forecasts[name] = {"ade": total / count, "fde": total_f / count, "windows": count}
        else:
            forecasts[name] = next(iter(per_size.values())).get(name, "n/a")  # type: ignore[assignment]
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
