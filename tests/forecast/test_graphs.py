"""Graphs vs a plain per-pair loop written from the formulas in shared/spec/PAPER.md."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.forecast.graphs import GraphConfig, available_graphs, build_graphs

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
    return start + velocity * np.arange(8)[:, None, None] + wobble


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
    config = GraphConfig(graph=graph, kernel=kernel, kernel_on=kernel_on, view_threshold=4.0)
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
    steps = np.diff(scene, axis=0, prepend=scene[:1])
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
    networkx = pytest.importorskip("networkx")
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
