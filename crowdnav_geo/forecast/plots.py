"""The paper's figures: Figure 1 (one pedestrian's neighbourhood) and Figure 3 (sampled futures)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from crowdnav_geo.data import WindowSet
from crowdnav_geo.forecast.datasets import split_windows
from crowdnav_geo.forecast.graphs import GraphConfig, kernel_matrix
from crowdnav_geo.io import atomic_path

#: Figure 3 uses the held-out univ model when it exists (the deploy weights saw univ's train files).
HELD_OUT_WEIGHTS = "models/{scene}-complete-inverse/weights.pt"


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def pick_window(windows: WindowSet, most: int = 9, least: int = 4) -> int:
    """A readable window: the first with the most pedestrians in [least, most] that all move."""
    counts = windows.num_peds
    for size in range(most, least - 1, -1):
        for w in np.flatnonzero(counts == size):
            speeds = np.linalg.norm(windows.obs_displacements[w, -1, :size], axis=-1)
            if (speeds > 0.1).all():
                return int(w)
    return int(np.argmax(counts))


def plot_figure1(
    out: str | os.PathLike[str],
    scene: str = "univ",
    window: int | None = None,
    graph: str = "fov",
    focus: int | None = None,
) -> Path:
    """Draw one pedestrian's neighbourhood at the last observed step, edge width by weight.

    Args:
        out: PNG path.
        scene: Test split to take the window from.
        window: Window index (default: :func:`pick_window`).
        graph: Neighbourhood (kernel: inverse distance on positions, as the figure draws it).
        focus: Pedestrian slot whose edges are drawn (default: the one with most neighbours).
    """
    plt = _pyplot()
    windows = split_windows(scene, "test")
    w = pick_window(windows) if window is None else window
    n = int(windows.num_peds[w])
    obs = windows.obs_positions[w, :, :n]
    config = GraphConfig(graph=graph, kernel="inverse", kernel_on="positions")
    weights = kernel_matrix(
        torch.from_numpy(obs[None]), torch.ones(1, n, dtype=torch.bool), config
    )[0, -1].numpy()
    if focus is None:
        focus = int(np.argmax((weights > 0).sum(axis=1)))
    now, heading = obs[-1], obs[-1] - obs[-2]
    fig, ax = plt.subplots(figsize=(6, 6))
    unit = heading[focus] / max(float(np.linalg.norm(heading[focus])), 1e-9)
    angle = np.degrees(np.arctan2(unit[1], unit[0]))
    from matplotlib.patches import Wedge

    ax.add_patch(
        Wedge(
            tuple(now[focus]),
            8.0,
            angle - 90,
            angle + 90,
            color="tab:orange",
            alpha=0.12,
            label="field of view (180°)",
        )
    )
    top = max(float(weights[focus].max()), 1e-9)
    for j in range(n):
        if weights[focus, j] > 0:
            ax.plot(
                *zip(now[focus], now[j], strict=True),
                color="tab:red",
                linewidth=0.5 + 5.0 * weights[focus, j] / top,
                alpha=0.8,
            )
    for i in range(n):
        ax.plot(obs[:, i, 0], obs[:, i, 1], color="0.6", linewidth=1)
    ax.quiver(
        now[:, 0],
        now[:, 1],
        heading[:, 0],
        heading[:, 1],
        angles="xy",
        scale_units="xy",
        scale=0.4,
        width=0.004,
        color="tab:blue",
    )
    ax.scatter(now[:, 0], now[:, 1], s=60, color="tab:blue", zorder=3, label="pedestrians (now)")
    ax.scatter(
        *now[focus], s=140, color="tab:orange", edgecolor="k", zorder=4, label=f"pedestrian {focus}"
    )
    ax.set_title(f"Figure 1: {graph} neighbourhood, 1/d weights ({scene} test window {w})")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, out)


def plot_figure3(
    out: str | os.PathLike[str],
    scene: str = "univ",
    window: int | None = None,
    weights: str | os.PathLike[str] | None = None,
    seed: int = 0,
    num_samples: int = 300,
) -> Path:
    """Draw the sampled predicted distribution with observed and true paths of one window.

    Args:
        out: PNG path.
        scene: Test split.
        window: Window index (default: :func:`pick_window`).
        weights: Weight file (default: the held-out model of ``scene`` if present, else deploy).
        seed: Sampling seed.
        num_samples: Trajectories drawn per pedestrian.
    """
    from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster

    plt = _pyplot()
    if weights is None:
        held_out = Path(HELD_OUT_WEIGHTS.format(scene=scene))
        weights = held_out if held_out.is_file() else None
    forecaster = GNNForecaster(weights)
    windows = split_windows(scene, "test")
    w = pick_window(windows) if window is None else window
    n = int(windows.num_peds[w])
    obs = windows.obs_positions[w, :, :n]
    truth = windows.pred_positions[w, :, :n]
    forecast = forecaster.predict(obs)
    samples = forecast.sample(num_samples, np.random.default_rng(seed))  # [S, 12, n, 2]
    fig, ax = plt.subplots(figsize=(7, 6))
    colours = plt.get_cmap("tab10")
    for i in range(n):
        c = colours(i % 10)
        pts = samples[:, :, i].reshape(-1, 2)
        ax.scatter(pts[:, 0], pts[:, 1], s=2, color=c, alpha=0.06, linewidths=0)
        ax.plot(obs[:, i, 0], obs[:, i, 1], color=c, linewidth=2)
        ax.plot(
            np.r_[obs[-1, i, 0], truth[:, i, 0]],
            np.r_[obs[-1, i, 1], truth[:, i, 1]],
            color=c,
            linewidth=1.5,
            linestyle="--",
        )
        ax.plot(forecast.mean[:, i, 0], forecast.mean[:, i, 1], color="k", linewidth=0.8, alpha=0.6)
    ax.plot([], [], color="0.3", linewidth=2, label="observed (3.2 s)")
    ax.plot([], [], color="0.3", linestyle="--", label="true future (4.8 s)")
    ax.plot([], [], color="k", linewidth=0.8, label="predicted mean")
    ax.scatter([], [], s=8, color="0.3", label=f"{num_samples} samples / pedestrian")
    source = Path(forecaster.checkpoint)
    ax.set_title(
        f"Figure 3: sampled predictions, {scene} test window {w}\n({source.parent.name} weights)"
    )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, out)


def _save(fig: Any, out: str | os.PathLike[str]) -> Path:
    plt = _pyplot()
    path = Path(out)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path
