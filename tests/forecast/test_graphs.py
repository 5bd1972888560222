"""Graphs vs a plain per-pair loop written from the formulas in shared/spec/PAPER.md."""

from __future__ import annotations

import functools
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast import gnn_forecaster
from crowdnav_geo.forecast.datasets import split_windows
from crowdnav_geo.forecast.evaluate import evaluate
from crowdnav_geo.forecast.gnn_forecaster import GNNForecaster
from crowdnav_geo.forecast.graphs import (
    GraphConfig,
    available_graphs,
    build_graphs,
    exact_geometry,
    kernel_matrix,
)

GRAPHS = ("complete", "view", "view_thresh", "approach", "approach_literal", "view_approach", "fov")
KERNELS = ("inverse", "exp")
KERNEL_ON = ("displacements", "positions")


def loop_graph(positions: np.ndarray, num_real: int, config: GraphConfig) -> np.ndarray:
    """positions [T, P, 2] float64 -> A [T, P, P], one pair at a time."""
    steps, peds = positions.shape[0], positions.shape[1]
    out = np.zeros((steps, peds, peds))
    for t in range(steps):

        def dp(i: int, t: int = t) -> np.ndarray:
            return positions[t, i] - positions[t - 1, i] if t > 0 else np.zeros(2)

        def dist(i: int, j: int, tt: int) -> float:
            return math.hypot(*(positions[tt, i] - positions[tt, j]))

        weights = np.zeros((peds, peds))
        for i, j in itertools.product(range(num_real), repeat=2):
            if i == j:
                continue
            view = float(np.dot(dp(i), dp(j))) > 0
            d_now = dist(i, j, t)
            d_before = dist(i, j, t - 1) if t > 0 else d_now
            edge = {
                "complete": True,
                "view": view,
                "view_thresh": view and d_now < config.view_threshold,
                "approach": d_now < d_before,
                "approach_literal": d_now > d_before,
                "view_approach": view and d_now < d_before,
                "fov": float(np.dot(positions[t, j] - positions[t, i], dp(i))) > 0,
            }[config.graph]
            if not edge:
                continue
            if config.kernel_on == "displacements":
                x = math.hypot(*(dp(i) - dp(j)))
            else:
                x = d_now
            if x == 0:
                continue
            weights[i, j] = 1.0 / x if config.kernel == "inverse" else math.exp(-x)
        for i in range(num_real):
            weights[i, i] = 1.0
        degree = weights.sum(axis=1)
        for i, j in itertools.product(range(num_real), repeat=2):
            identity = 1.0 if i == j else 0.0
            out[t, i, j] = identity - weights[i, j] / math.sqrt(degree[i] * degree[j])
    return out


def random_scene(rng: np.random.Generator, peds: int) -> np.ndarray:
    start = rng.uniform(-6, 6, (1, peds, 2))
    velocity = rng.normal(0, 0.5, (1, peds, 2))
    wobble = rng.normal(0, 0.1, (8, peds, 2)).cumsum(axis=0)
    # Graphs are built from positions rounded to 4 decimals (as the reference): test on such data.
    return np.round(start + velocity * np.arange(8)[:, None, None] + wobble, 4)


def edge_case_scenes() -> list[tuple[str, np.ndarray, int]]:
    rng = np.random.default_rng(1)
    coincident = random_scene(rng, 4)
    coincident[:, 1] = coincident[:, 0]  # same place, same motion
    stationary = random_scene(rng, 4)
    stationary[:, 2] = stationary[0, 2]  # never moves
    stationary[:, 3] = stationary[0, 3]
    single = random_scene(rng, 1)
    padded = np.zeros((8, 6, 2))
    padded[:, :3] = random_scene(rng, 3)
    return [
        ("coincident", coincident, 4),
        ("stationary", stationary, 4),
        ("single", single, 1),
        ("padded", padded, 3),
    ]


def batch_of(scenes: list[tuple[str, np.ndarray, int]]) -> tuple[torch.Tensor, torch.Tensor]:
    width = max(s.shape[1] for _, s, _ in scenes)
    positions = np.zeros((len(scenes), 8, width, 2))
    mask = np.zeros((len(scenes), width), dtype=bool)
    for b, (_, scene, real) in enumerate(scenes):
        positions[b, :, : scene.shape[1]] = scene
        mask[b, :real] = True
    return torch.from_numpy(positions), torch.from_numpy(mask)


@pytest.mark.parametrize("graph", GRAPHS)
@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("kernel_on", KERNEL_ON)
def test_batched_graph_matches_pair_loop(graph: str, kernel: str, kernel_on: str) -> None:
    rng = np.random.default_rng(0)
    config = GraphConfig(graph=graph, kernel=kernel, kernel_on=kernel_on, view_threshold=4.0)  # type: ignore[arg-type]
    scenes = [(f"random{k}", random_scene(rng, n), n) for k, n in enumerate((2, 5, 7))]
    scenes += edge_case_scenes()
    positions, mask = batch_of(scenes)
    batched = build_graphs(positions, mask, config).numpy()
    for b, (name, _scene, real) in enumerate(scenes):
        expected = loop_graph(positions[b].numpy(), real, config)
        np.testing.assert_allclose(batched[b], expected, atol=1e-6, err_msg=name)


def test_graphs_have_edges_on_random_scenes() -> None:
    # Guard against a vacuous comparison: every graph has some off-diagonal weight.
    positions, mask = batch_of([("r", random_scene(np.random.default_rng(3), 6), 6)])
    for graph in GRAPHS:
        adjacency = build_graphs(positions, mask, GraphConfig(graph=graph, kernel_on="positions"))
        off_diagonal = adjacency[0, 1:] * (1 - torch.eye(6, dtype=adjacency.dtype))
        assert off_diagonal.abs().sum() > 0, graph


def test_complete_inverse_displacements_equals_social_stgcnn() -> None:
    # The reference: K_hk = 1/||v_h - v_k|| (0 if equal), self loops 1, then networkx's
    # normalized Laplacian D^-1/2 (D - A) D^-1/2.
    rng = np.random.default_rng(5)
    scene = random_scene(rng, 5)
    scene[:, 4] = scene[:, 3] + 0.5  # parallel walkers: equal displacements, no edge
    positions, mask = batch_of([("r", scene, 5)])
    ours = build_graphs(positions, mask, GraphConfig()).numpy()[0]
    # Displacements of 4-decimal positions, snapped to 4 decimals: the parallel walkers' are equal.
    steps = np.round(np.diff(scene, axis=0, prepend=scene[:1]), 4)
    for t in range(8):
        adjacency = np.eye(5)
        for h, k in itertools.combinations(range(5), 2):
            norm = math.hypot(*(steps[t, h] - steps[t, k]))
            adjacency[h, k] = adjacency[k, h] = 0.0 if norm == 0 else 1.0 / norm
        degree = adjacency.sum(axis=1)
        inv_sqrt = np.diag(1.0 / np.sqrt(degree))
        laplacian = inv_sqrt @ (np.diag(degree) - adjacency) @ inv_sqrt
        np.testing.assert_allclose(ours[t], laplacian, atol=1e-9)
    np.testing.assert_array_equal(ours[0], np.zeros((5, 5)))  # first step: A = 0
    assert ours[3, 3, 4] == 0.0


def test_networkx_normalized_laplacian_agrees() -> None:
    import networkx  # installed with torch: fails, never skips

    scene = random_scene(np.random.default_rng(9), 4)
    positions, mask = batch_of([("r", scene, 4)])
    ours = build_graphs(positions, mask, GraphConfig()).numpy()[0, 5]
    steps = scene[5] - scene[4]
    adjacency = np.eye(4)
    for h, k in itertools.combinations(range(4), 2):
        adjacency[h, k] = adjacency[k, h] = 1.0 / math.hypot(*(steps[h] - steps[k]))
    graph = networkx.from_numpy_array(adjacency)
    np.testing.assert_allclose(
        ours, networkx.normalized_laplacian_matrix(graph).toarray(), atol=1e-9
    )


def test_fov_is_directed() -> None:
    # 0 walks towards 1 (1 is ahead of 0); 1 walks away from 0 (0 is behind 1).
    scene = np.zeros((8, 2, 2))
    scene[:, 0, 0] = np.arange(8) * 0.3
    scene[:, 1, 0] = 5.0 + np.arange(8) * 0.3
    positions, mask = batch_of([("r", scene, 2)])
    adjacency = build_graphs(positions, mask, GraphConfig(graph="fov", kernel_on="positions"))
    assert adjacency[0, 4, 0, 1] < 0  # 0 sees 1
    assert adjacency[0, 4, 1, 0] == 0  # 1 does not see 0


def test_every_graph_is_registered_and_unknown_names_fail() -> None:
    assert set(GRAPHS) <= set(available_graphs())
    with pytest.raises(ConfigError, match=r"unknown graph 'veiw'.*'view'"):
        GraphConfig(graph="veiw")
    with pytest.raises(ConfigError, match="unknown kernel"):
        GraphConfig(kernel="gauss")
    with pytest.raises(ConfigError, match="view_threshold"):
        GraphConfig(view_threshold=0.0)


def test_equal_displacements_in_the_data_get_no_inverse_edge(data_root: Path) -> None:
    # eth test window 50, step 6: both pedestrians move by (0.80, 0.27) in the 2-decimal data.
    # Formed in float32 their displacements differ by ~1e-7 (inverse weight ~8e6); the
    # reference's rounding gives 0, and so must we, in float64 and in float32.
    windows = split_windows("eth", "test", data_root)
    n = int(windows.num_peds[50])
    positions = torch.from_numpy(windows.obs_positions[50:51, :, :n])
    mask = torch.ones(1, n, dtype=torch.bool)
    naive = positions[0, 6] - positions[0, 5]
    assert n == 2 and 0 < float((naive[0] - naive[1]).abs().max()) < 1e-6  # the trap is there
    for dtype in (torch.float64, torch.float32):
        weights = kernel_matrix(positions, mask, GraphConfig(), dtype)
        assert weights.dtype == dtype
        assert float(weights[0, 6].abs().max()) == 0.0
    adjacency = build_graphs(positions, mask, GraphConfig())
    assert adjacency.dtype == torch.float32
    np.testing.assert_array_equal(adjacency[0, 6].numpy(), np.zeros((2, 2)))  # K = 0: A = 0


def test_exact_geometry_recovers_the_recorded_decimals() -> None:
    recorded = torch.tensor([[[[10.53, 3.27]], [[10.51, 3.25]]]], dtype=torch.float32)
    positions, steps = exact_geometry(recorded)
    assert positions.dtype == torch.float64
    assert float(positions[0, 0, 0, 0]) == 10.53  # the float64 nearest to the recorded value
    assert float(steps[0, 1, 0, 0]) == -0.02 and float(steps[0, 1, 0, 1]) == -0.02
    assert float(steps[0, 0].abs().max()) == 0.0


def _graphs_of_recorded_decimals(
    history: torch.Tensor, mask: torch.Tensor, graph: GraphConfig
) -> torch.Tensor:
    # What float64 data read from the text files gives: the recorded decimals, in float64.
    exact = torch.from_numpy(np.round(history.numpy().astype(np.float64), 4))
    return build_graphs(exact, mask, graph, dtype=torch.float64).float()


def test_test_split_ade_does_not_depend_on_graph_precision(
    data_root: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # eth test graphs rebuilt from the float32 windows in float32, and from the recorded decimals
    # in float64: same ADE to 1e-3. The trained deploy network is fed the directed fov graph, the
    # most sensitive one (its float32-cancellation ADE was NaN/unbounded without the rounding).
    windows = split_windows("eth", "test", data_root)
    model = GNNForecaster().model
    builders = {
        "float32": functools.partial(build_graphs, dtype=torch.float32),
        "float64 decimals": _graphs_of_recorded_decimals,
    }
    results = {}
    monkeypatch.setattr(GNNForecaster, "numpy_graphs", False)  # every graph via build_graphs
    for graph in (GraphConfig(), GraphConfig(graph="fov")):
        for name, builder in builders.items():
            monkeypatch.setattr(gnn_forecaster, "build_graphs", builder)
            metrics = evaluate(GNNForecaster.from_model(model, graph), windows, seeds=(0,))
            results[name] = (metrics["ade"]["mean"], metrics["ade_mean_forecast"])
        assert np.isfinite(results["float32"]).all()
        np.testing.assert_allclose(
            results["float32"], results["float64 decimals"], atol=1e-3, err_msg=graph.graph
        )


def test_first_step_has_edges_only_for_kernels_on_positions() -> None:
    positions, mask = batch_of([("r", random_scene(np.random.default_rng(4), 4), 4)])
    off_diagonal = 1 - torch.eye(4, dtype=torch.float32)
    on_steps = build_graphs(positions.float(), mask, GraphConfig())[0, 0]
    on_positions = build_graphs(positions.float(), mask, GraphConfig(kernel_on="positions"))[0, 0]
    assert float(on_steps.abs().max()) == 0.0  # K = 0 -> A = 0 at t = 0
    assert bool(((on_positions.abs() > 0) | (off_diagonal == 0)).all())  # every pair: an edge
