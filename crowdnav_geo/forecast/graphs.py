"""Geometric interaction graphs over pedestrians, vectorised over batch x time x pedestrians.

Per observed step t, a neighbourhood (which pairs have an edge) and a kernel (the weight of an
edge) give a weighted adjacency K_t [P, P]; the normalisation of the Social-STGCNN reference turns
it into A_t = I - D^-1/2 (K_t + I) D^-1/2 with D the row sums of K_t + I.

Conventions:
    - Walking direction dp_i(t) = p_i(t) - p_i(t-1), the backward difference (a forecast never
      reads the future); dp_i(0) = 0, so direction-based graphs have no edges at t = 0.
    - Row i of K lists what pedestrian i aggregates from: the network computes
      out_i = sum_j A_ij x_j. Every paper graph is symmetric; ``fov`` is directed (K_ij > 0 when
      j is in front of i), and its degree D_ii counts the pedestrians i sees.
    - Padded pedestrians have no edges, and their rows and columns of A are zero.
    - A kernel weight is 0 when the two points coincide (as the reference's ``anorm``). With
      kernels on displacements every step-0 displacement is 0, so K = 0 and A = 0 at t = 0
      exactly as the reference; with kernels on positions (and for ``fov``'s positions) step 0
      has edges like any other.
    - Exact geometry: graphs are built in float64 from positions rounded to 4 decimals (0.1 mm,
      as the reference rounds its data), and the displacements are rounded to 4 decimals too
      (:func:`exact_geometry`). Equal displacements in the data are then bitwise equal in any
      precision, so their kernel distance is exactly 0 and the inverse weight 0, as the
      reference's, instead of the ~1e7 that float32 cancellation (|dp_i - dp_j| ~ 1e-7) gives.
      The adjacency is returned in the input's dtype.

Neighbourhoods and kernels are small classes in registries keyed by name
(:func:`register_neighbourhood`, :func:`register_kernel`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, TypeVar

import torch
from torch import Tensor

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.registry import lookup, registering

KernelOn = Literal["displacements", "positions"]


@dataclass(frozen=True)
class GraphConfig:
    """Which graph to build.

    Attributes:
        graph: Neighbourhood name (``complete``, ``view``, ``view_thresh``, ``approach``,
            ``approach_literal``, ``view_approach``, ``fov``).
        kernel: Edge weight name (``inverse``: 1/||x_i - x_j||, ``exp``: exp(-||x_i - x_j||)).
        kernel_on: What x is: per-step ``displacements`` (the reference) or ``positions``
            (the paper's text).
        view_threshold: Distance limit of ``view_thresh`` [m].
    """

    graph: str = "complete"
    kernel: str = "inverse"
    kernel_on: KernelOn = "displacements"
    view_threshold: float = 5.0  # [m]

    def __post_init__(self) -> None:
        neighbourhood_class(self.graph)
        kernel_class(self.kernel)
        if self.kernel_on not in ("displacements", "positions"):
            raise ConfigError(
                f"kernel_on must be 'displacements' or 'positions', got {self.kernel_on!r}"
            )
        if not self.view_threshold > 0:
            raise ConfigError(f"view_threshold must be > 0 m, got {self.view_threshold}")


class SceneGeometry:
    """Pairwise quantities a neighbourhood may use, computed on first access.

    Attributes:
        positions: [B, T, P, 2] absolute positions [m].
        steps: [B, T, P, 2] displacements p(t) - p(t-1) [m]; step 0 is 0.
        config: The graph configuration (thresholds).
    """

    def __init__(self, positions: Tensor, steps: Tensor, config: GraphConfig) -> None:
        self.positions = positions
        self.steps = steps
        self.config = config

    @functools.cached_property
    def distances(self) -> Tensor:
        """[B, T, P, P] ||p_i(t) - p_j(t)|| [m]."""
        return pairwise_distances(self.positions)

    @functools.cached_property
    def step_distances(self) -> Tensor:
        """[B, T, P, P] ||dp_i(t) - dp_j(t)|| [m]."""
        return pairwise_distances(self.steps)

    @property
    def previous_distances(self) -> Tensor:
        """[B, T, P, P] distances at t - 1; at t = 0 the same as at t (so no approach edge)."""
        return torch.cat([self.distances[:, :1], self.distances[:, :-1]], dim=1)

    @property
    def walking_agreement(self) -> Tensor:
        """[B, T, P, P] dp_i . dp_j."""
        return self.steps @ self.steps.transpose(-1, -2)


class Neighbourhood:
    """Which pairs (i, j) have an edge at each step. Subclasses implement :meth:`edges`."""

    name: str = ""

    def edges(self, scene: SceneGeometry) -> Tensor | None:
        """Bool [B, T, P, P] edges, or None for every pair (the diagonal is ignored)."""
        raise NotImplementedError


class Kernel:
    """The weight of an existing edge from the distance between its two points."""

    name: str = ""

    def weight(self, distance: Tensor) -> Tensor:
        """Weights [...] from distances [...] [m]; must be 0 where ``distance`` is 0."""
        raise NotImplementedError


N = TypeVar("N", bound=type[Neighbourhood])
K = TypeVar("K", bound=type[Kernel])
_NEIGHBOURHOODS: dict[str, type[Neighbourhood]] = {}
_KERNELS: dict[str, type[Kernel]] = {}


def register_neighbourhood(name: str) -> Callable[[N], N]:
    """Class decorator registering a :class:`Neighbourhood` under ``name``."""
    return registering(_NEIGHBOURHOODS, name)


def register_kernel(name: str) -> Callable[[K], K]:
    """Class decorator registering a :class:`Kernel` under ``name``."""
    return registering(_KERNELS, name)


def neighbourhood_class(name: str) -> type[Neighbourhood]:
    """The neighbourhood registered under ``name``."""
    return lookup("graph", name, _NEIGHBOURHOODS)


def kernel_class(name: str) -> type[Kernel]:
    """The kernel registered under ``name``."""
    return lookup("kernel", name, _KERNELS)


def available_graphs() -> tuple[str, ...]:
    """Registered neighbourhood names."""
    return tuple(sorted(_NEIGHBOURHOODS))


def available_kernels() -> tuple[str, ...]:
    """Registered kernel names."""
    return tuple(sorted(_KERNELS))


@register_neighbourhood("complete")
class CompleteNeighbourhood(Neighbourhood):
    """Social-STGCNN: every pair."""

    def edges(self, scene: SceneGeometry) -> Tensor | None:
        """No restriction: every pair."""
        return None


@register_neighbourhood("view")
class ViewNeighbourhood(Neighbourhood):
    """Graph 1: walking directions less than 90 degrees apart, dp_i . dp_j > 0."""

    def edges(self, scene: SceneGeometry) -> Tensor | None:
        """dp_i . dp_j > 0."""
        return scene.walking_agreement > 0


@register_neighbourhood("view_thresh")
class ViewThresholdNeighbourhood(Neighbourhood):
    """Graph 2: ``view`` and d_ij < ``view_threshold``."""

    def edges(self, scene: SceneGeometry) -> Tensor | None:
        """View and closer than the threshold."""
        near = scene.distances < scene.config.view_threshold
        return (scene.walking_agreement > 0) & near


@register_neighbourhood("approach")
class ApproachNeighbourhood(Neighbourhood):
    """Graph 3 as the paper's text says: the distance decreases, d_ij(t) < d_ij(t-1)."""

    def edges(self, scene: SceneGeometry) -> Tensor | None:
        """Pairs getting closer."""
        return scene.distances < scene.previous_distances


@register_neighbourhood("approach_literal")
class ApproachLiteralNeighbourhood(Neighbourhood):
    """Graph 3 as the paper's formula reads, d(t+1) > d(t), made causal: d_ij(t) > d_ij(t-1)."""

    def edges(self, scene: SceneGeometry) -> Tensor | None:
        """Pairs moving apart."""
        return scene.distances > scene.previous_distances


@register_neighbourhood("view_approach")
class ViewApproachNeighbourhood(Neighbourhood):
    """Graph 4: ``view`` and ``approach``."""

    def edges(self, scene: SceneGeometry) -> Tensor | None:
        """View and getting closer."""
        return (scene.walking_agreement > 0) & (scene.distances < scene.previous_distances)


@register_neighbourhood("fov")
class FieldOfViewNeighbourhood(Neighbourhood):
    """Ours: a 180-degree field of view, (p_j - p_i) . dp_i > 0 (directed: i sees j)."""

    def edges(self, scene: SceneGeometry) -> Tensor | None:
        """J in front of i."""
        p, dp = scene.positions, scene.steps
        # (p_j - p_i) . dp_i = dp_i . p_j - dp_i . p_i
        ahead = dp @ p.transpose(-1, -2) - (p * dp).sum(-1)[..., :, None]
        return ahead > 0


@register_kernel("inverse")
class InverseKernel(Kernel):
    """Kernel 1: 1 / ||x_i - x_j||."""

    def weight(self, distance: Tensor) -> Tensor:
        """1/d, 0 at d = 0."""
        positive = distance > 0
        return torch.where(positive, 1.0 / torch.where(positive, distance, 1.0), 0.0)


@register_kernel("exp")
class ExpKernel(Kernel):
    """Kernel 2: exp(-||x_i - x_j||)."""

    def weight(self, distance: Tensor) -> Tensor:
        """exp(-d), 0 at d = 0."""
        return torch.where(distance > 0, torch.exp(-distance), 0.0)


#: Decimals the positions and displacements are rounded to before building graphs (0.1 mm).
GRAPH_DECIMALS = 4
#: How graphs are computed, recorded in training cards (older cards lack it: float32 graphs).
GRAPH_NUMERICS = "float64, positions and displacements rounded to 4 decimals"


def step_displacements(positions: Tensor) -> Tensor:
    """[..., T, P, 2] -> per-step p(t) - p(t-1), with step 0 set to 0."""
    steps = torch.zeros_like(positions)
    steps[..., 1:, :, :] = positions[..., 1:, :, :] - positions[..., :-1, :, :]
    return steps


def round_decimals(values: Tensor, decimals: int = GRAPH_DECIMALS) -> Tensor:
    """``values`` rounded to ``decimals`` decimals (half to even, as ``np.around``)."""
    scale = 10.0**decimals
    return torch.round(values * scale) / scale


def exact_geometry(positions: Tensor, dtype: torch.dtype = torch.float64) -> tuple[Tensor, Tensor]:
    """Positions and displacements for graph building, free of cancellation noise.

    Positions are cast to ``dtype`` and rounded to :data:`GRAPH_DECIMALS` decimals (float32
    data such as 10.53 -> 10.529999733 return to the recorded 10.53); displacements are formed
    from them and rounded again, so two displacements equal in the data are bitwise equal and
    |dp_i - dp_j| is exactly 0 (inverse weight 0, as the reference) in float64 and in float32.

    Args:
        positions: [..., T, P, 2] absolute positions [m], any float dtype.
        dtype: Compute dtype (float64 by default; float32 is exact to ~1e-7 relative).

    Returns:
        ``(positions, steps)``, both [..., T, P, 2] in ``dtype`` [m]; step 0 is 0.
    """
    rounded = round_decimals(positions.to(dtype))
    return rounded, round_decimals(step_displacements(rounded))


def pairwise_distances(points: Tensor) -> Tensor:
    """[..., P, 2] -> [..., P, P] Euclidean distances (exactly 0 for coincident points)."""
    x, y = points[..., 0], points[..., 1]  # per axis: ~5x faster than a size-2 reduction
    dx = x[..., :, None] - x[..., None, :]
    dy = y[..., :, None] - y[..., None, :]
    return torch.sqrt(dx * dx + dy * dy)


def kernel_matrix(
    positions: Tensor,
    mask: Tensor,
    config: GraphConfig,
    dtype: torch.dtype = torch.float64,
    scale: Tensor | None = None,
) -> Tensor:
    """Weighted adjacency K before normalisation, built on :func:`exact_geometry`.

    Args:
        positions: [B, T, P, 2] absolute positions [m].
        mask: bool [B, P] real (not padded) pedestrians.
        config: Graph, kernel and thresholds.
        dtype: Compute and result dtype.
        scale: Optional [B] factors multiplying each window's exact geometry (the scale
            augmentation); applied after rounding, so equal displacements stay equal.

    Returns:
        [B, T, P, P] edge weights in ``dtype``; zero diagonal, zero rows/columns for padding.
    """
    exact_positions, steps = exact_geometry(positions, dtype)
    if scale is not None:
        factor = scale.to(dtype)[:, None, None, None]
        exact_positions, steps = exact_positions * factor, steps * factor
    scene = SceneGeometry(exact_positions, steps, config)
    on_steps = config.kernel_on == "displacements"
    weights = kernel_class(config.kernel)().weight(
        scene.step_distances if on_steps else scene.distances
    )
    edges = neighbourhood_class(config.graph)().edges(scene)
    num_peds = positions.shape[-2]
    allowed = (mask[:, :, None] & mask[:, None, :]) & ~torch.eye(
        num_peds, dtype=torch.bool, device=positions.device
    )
    keep = allowed[:, None] if edges is None else edges & allowed[:, None]
    return torch.where(keep, weights, 0.0)


def normalise(kernel: Tensor, mask: Tensor) -> Tensor:
    """A = I - D^-1/2 (K + I) D^-1/2, D = row sums of K + I; zero for padded pedestrians.

    Args:
        kernel: [B, T, P, P] weights K.
        mask: bool [B, P].
    """
    eye = torch.eye(kernel.shape[-1], dtype=kernel.dtype, device=kernel.device)
    with_loops = kernel + eye
    inv_sqrt_degree = with_loops.sum(-1).rsqrt()  # degree >= 1
    scaled = inv_sqrt_degree[..., :, None] * with_loops * inv_sqrt_degree[..., None, :]
    laplacian = eye - scaled
    pair = (mask[:, :, None] & mask[:, None, :])[:, None]
    return torch.where(pair, laplacian, 0.0)


def build_graphs(
    positions: Tensor,
    mask: Tensor,
    config: GraphConfig,
    dtype: torch.dtype = torch.float64,
    scale: Tensor | None = None,
) -> Tensor:
    """Normalised adjacency of every observed step.

    Args:
        positions: [B, T, P, 2] absolute positions [m].
        mask: bool [B, P].
        config: Which graph.
        dtype: Compute dtype (float64: the reference's arithmetic; float32 only to test that
            no result depends on it).
        scale: Optional [B] geometry factors (see :func:`kernel_matrix`).

    Returns:
        [B, T, P, P] normalised adjacency A_t, in ``positions``' dtype.
    """
    kernel = kernel_matrix(positions, mask, config, dtype, scale)
    return normalise(kernel, mask).to(positions.dtype)
