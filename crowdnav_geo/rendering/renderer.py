"""Pygame drawing of a crowd scene: pedestrians with trails, robot, goal, walls and forecasts.

Every frame carries its key: a legend (robot, goal, humans, forecast means and their 1-sigma
ellipses, walls, the forecaster's name), a scale bar and the step number and time.

This is the only module that imports pygame, and only when a :class:`CrowdRenderer` is built. Set
``SDL_VIDEODRIVER=dummy`` for headless ``rgb_array`` rendering (done automatically when the mode is
``rgb_array`` and no driver is set).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

BACKGROUND = (250, 250, 247)
WALL_COLOR = (60, 60, 60)
ROBOT_COLOR = (235, 180, 20)
ROBOT_TRAIL_COLOR = (225, 150, 0)
GOAL_COLOR = (200, 30, 30)
TEXT_COLOR = (30, 30, 30)
GRID_COLOR = (228, 228, 224)
#: Pedestrian colours (cycled by slot index), a colour-blind-friendly qualitative palette.
PALETTE = (
    (0, 114, 178),
    (0, 158, 115),
    (204, 121, 167),
    (86, 180, 233),
    (213, 94, 0),
    (117, 112, 179),
    (102, 166, 30),
    (166, 118, 29),
    (27, 158, 119),
    (231, 41, 138),
)
#: Forecast frames (1-based, of 12) that get an uncertainty ellipse; means are drawn for all.
ELLIPSE_FRAMES = (4, 8, 12)
ELLIPSE_POINTS = 24
#: [m] a trail step longer than this is a jump (an exit and re-entry), not walking: not drawn.
TRAIL_JUMP_M = 2.0
LEGEND_BACKGROUND = (255, 255, 255, 215)
LEGEND_BORDER = (170, 170, 170)
#: Lengths a scale bar may show [m]; the longest that fits in SCALE_BAR_MAX_PX is drawn.
SCALE_BAR_M = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
SCALE_BAR_MAX_PX = 120


def _import_pygame() -> Any:
    try:
        import pygame
    except ImportError as error:  # pragma: no cover - pygame-ce is a core dependency
        from gymnasium.error import DependencyNotInstalled

        raise DependencyNotInstalled(
            "Rendering needs pygame: pip install pygame-ce (part of crowdnav-geo's dependencies)"
        ) from error
    return pygame


def ellipse_outline(
    center: np.ndarray, sigma: np.ndarray, rho: float, scale: float = 1.0
) -> np.ndarray:
    """Points [24, 2] m of the ``scale``-sigma ellipse of a 2-D Gaussian.

    Args:
        center: [2] mean [m].
        sigma: [2] standard deviations in x and y [m].
        rho: correlation of x and y in (-1, 1).
        scale: how many standard deviations the outline lies at.
    """
    sx, sy = float(sigma[0]), float(sigma[1])
    cov = np.array([[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]])
    values, vectors = np.linalg.eigh(cov)
    radii = np.sqrt(np.clip(values, 0.0, None)) * scale
    angles = np.linspace(0.0, math.tau, ELLIPSE_POINTS, endpoint=False)
    unit = np.stack([np.cos(angles) * radii[0], np.sin(angles) * radii[1]], axis=1)
    return np.asarray(center) + unit @ vectors.T


class CrowdRenderer:
    """Draws scenes produced by :meth:`CrowdGeoEnv.render_scene`.

    The view is fitted to the robot, its goal, the walls and the humans at the first frame of each
    episode (``time == 0``); the robot's path since then is drawn as a trail.

    Args:
        mode: ``"rgb_array"`` (return ``uint8 [H, W, 3]``) or ``"human"`` (show a window).
        size: window size [pixels].
        fps: frame rate of the ``human`` window.
        legend: draw the legend (top right) and the scale bar (bottom left).
    """

    def __init__(self, mode: str, size: int = 640, fps: int = 10, legend: bool = True) -> None:
        if mode == "rgb_array":
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        self.pygame = _import_pygame()
        self.mode = mode
        self.size = size
        self.fps = fps
        self.pygame.font.init()  # not pygame.init(): that also opens the audio device
        self.font = self.pygame.font.Font(None, 20)
        self.small_font = self.pygame.font.Font(None, 17)
        self.legend = legend
        #: Pixel rectangle (x, y, width, height) of the last legend drawn, None before the first.
        self.legend_rect: tuple[int, int, int, int] | None = None
        self.window: Any = None
        self.clock: Any = None
        self._bounds: tuple[float, float, float] | None = None  # centre x, centre y, half width

    # ------------------------------------------------------------------ coordinates
    def _fit(self, scene: Mapping[str, Any]) -> None:
        points = [np.asarray(scene["robot"]).reshape(1, 2), np.asarray(scene["goal"]).reshape(1, 2)]
        present = np.asarray(scene["human_present"], bool)
        if present.any():
            points.append(np.asarray(scene["humans"])[present])
        for wall in _wall_segments(scene["walls"]):
            points.append(wall)
        cloud = np.concatenate(points, axis=0)
        low, high = cloud.min(axis=0), cloud.max(axis=0)
        centre = (low + high) / 2.0
        half = max(float((high - low).max()) / 2.0 + 1.0, 5.0)
        self._bounds = (float(centre[0]), float(centre[1]), half)

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """World [..., 2] m -> pixel [..., 2] (y up in the world is up on screen)."""
        assert self._bounds is not None
        cx, cy, half = self._bounds
        scale = self.size / (2.0 * half)
        pts = np.asarray(points, dtype=np.float64)
        x = (pts[..., 0] - cx) * scale + self.size / 2.0
        y = self.size / 2.0 - (pts[..., 1] - cy) * scale
        return np.stack([x, y], axis=-1)

    def _length(self, metres: float) -> float:
        assert self._bounds is not None
        return metres * self.size / (2.0 * self._bounds[2])

    # ------------------------------------------------------------------ drawing
    def render(self, scene: Mapping[str, Any]) -> np.ndarray | None:
        """Draw ``scene``; return the frame in ``rgb_array`` mode, else None."""
        pg = self.pygame
        if self._bounds is None or scene["time"] == 0.0:
            self._fit(scene)
            self._robot_trail: list[np.ndarray] = []
        self._robot_trail.append(np.asarray(scene["robot"], dtype=np.float64).copy())
        canvas = pg.Surface((self.size, self.size))
        canvas.fill(BACKGROUND)
        self._draw_grid(canvas)
        overlay = pg.Surface((self.size, self.size), pg.SRCALPHA)
        self._draw_walls(canvas, scene)
        self._draw_trails(canvas, scene)
        self._draw_forecasts(canvas, overlay, scene)
        canvas.blit(overlay, (0, 0))
        self._draw_humans(canvas, scene)
        self._draw_robot(canvas, scene)
        self._draw_text(canvas, scene)
        if self.legend:
            self._draw_scale_bar(canvas)
            self._draw_legend(canvas, scene)
        if self.mode == "human":
            if self.window is None:
                pg.display.init()
                self.window = pg.display.set_mode((self.size, self.size))
                pg.display.set_caption("CrowdGeo")
                self.clock = pg.time.Clock()
            self.window.blit(canvas, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.ascontiguousarray(np.transpose(pg.surfarray.pixels3d(canvas), (1, 0, 2)))

    def _draw_grid(self, canvas: Any) -> None:
        assert self._bounds is not None
        cx, cy, half = self._bounds
        for value in range(math.floor(cx - half), math.ceil(cx + half) + 1):
            x = self.to_pixels(np.array([value, cy]))[0]
            self.pygame.draw.line(canvas, GRID_COLOR, (x, 0), (x, self.size))
        for value in range(math.floor(cy - half), math.ceil(cy + half) + 1):
            y = self.to_pixels(np.array([cx, value]))[1]
            self.pygame.draw.line(canvas, GRID_COLOR, (0, y), (self.size, y))

    def _draw_walls(self, canvas: Any, scene: Mapping[str, Any]) -> None:
        width = max(2, round(self._length(0.1)))
        for segment in _wall_segments(scene["walls"]):
            pixels = self.to_pixels(segment)
            if len(pixels) == 2:
                self.pygame.draw.line(canvas, WALL_COLOR, pixels[0], pixels[1], width)
            else:
                self.pygame.draw.polygon(canvas, WALL_COLOR, [tuple(p) for p in pixels])

    def _draw_trails(self, canvas: Any, scene: Mapping[str, Any]) -> None:
        trails = np.asarray(scene["trails"])  # [T, H, 2]
        present = np.asarray(scene["trail_present"], bool)
        if trails.ndim != 3 or trails.shape[0] < 2:
            return
        pixels = self.to_pixels(trails)
        # a trail breaks where the pedestrian was absent or jumped (left and re-entered the scene)
        jumps = np.linalg.norm(np.diff(trails, axis=0), axis=-1) > TRAIL_JUMP_M  # [T - 1, H]
        linked = present[1:] & present[:-1] & ~jumps
        for h in range(trails.shape[1]):
            color = _fade(PALETTE[h % len(PALETTE)], 0.5)
            run: list[tuple[float, float]] = []
            for t in range(trails.shape[0]):
                if run and not linked[t - 1, h]:
                    self._draw_polyline(canvas, color, run)
                    run = []
                if present[t, h]:
                    run.append(tuple(pixels[t, h]))
            self._draw_polyline(canvas, color, run)

    def _draw_polyline(self, canvas: Any, color: tuple[int, int, int], points: list[Any]) -> None:
        if len(points) >= 2:
            self.pygame.draw.lines(canvas, color, False, points, 2)

    def _draw_forecasts(self, canvas: Any, overlay: Any, scene: Mapping[str, Any]) -> None:
        mean = scene.get("forecast_mean")
        mask = scene.get("forecast_mask")
        if mean is None or mask is None or not np.any(mask):
            return
        sigma, rho = np.asarray(scene["forecast_sigma"]), np.asarray(scene["forecast_rho"])
        pixels = self.to_pixels(mean)  # [12, H, 2]
        start = self.to_pixels(np.asarray(scene["humans"]))
        for h in np.flatnonzero(mask):
            color = PALETTE[h % len(PALETTE)]
            for frame in ELLIPSE_FRAMES:
                k = frame - 1
                if sigma[k, h].max() <= 1e-6:
                    continue
                outline = self.to_pixels(ellipse_outline(mean[k, h], sigma[k, h], float(rho[k, h])))
                self.pygame.draw.polygon(overlay, (*color, 40), [tuple(p) for p in outline])
                self.pygame.draw.polygon(overlay, (*color, 120), [tuple(p) for p in outline], 1)
            path = [tuple(start[h]), *[tuple(p) for p in pixels[:, h]]]
            self.pygame.draw.lines(canvas, color, False, path, 1)
            for point in pixels[:, h]:
                self.pygame.draw.circle(canvas, color, tuple(point), 2)

    def _draw_humans(self, canvas: Any, scene: Mapping[str, Any]) -> None:
        positions = self.to_pixels(np.asarray(scene["humans"]))
        radii = np.asarray(scene["human_radii"])
        for h in np.flatnonzero(np.asarray(scene["human_present"], bool)):
            radius = max(2, round(self._length(float(radii[h]))))
            center = tuple(positions[h])
            self.pygame.draw.circle(canvas, PALETTE[h % len(PALETTE)], center, radius)
            self.pygame.draw.circle(canvas, (20, 20, 20), center, radius, 1)

    def _draw_robot(self, canvas: Any, scene: Mapping[str, Any]) -> None:
        pg = self.pygame
        goal = self.to_pixels(np.asarray(scene["goal"]))
        tolerance = max(3, round(self._length(float(scene["goal_tolerance"]))))
        pg.draw.circle(canvas, GOAL_COLOR, tuple(goal), tolerance, 2)
        arm = tolerance * 0.7
        pg.draw.line(canvas, GOAL_COLOR, goal - arm, goal + arm, 2)
        pg.draw.line(
            canvas, GOAL_COLOR, goal + np.array([-arm, arm]), goal + np.array([arm, -arm]), 2
        )
        if len(self._robot_trail) >= 2:
            path = [tuple(p) for p in self.to_pixels(np.stack(self._robot_trail))]
            pg.draw.lines(canvas, ROBOT_TRAIL_COLOR, False, path, 2)
        robot = np.asarray(scene["robot"])
        radius_m = float(scene["robot_radius"])
        center = self.to_pixels(robot)
        radius = max(3, round(self._length(radius_m)))
        color = (220, 40, 40) if scene.get("collision") else ROBOT_COLOR
        pg.draw.circle(canvas, color, tuple(center), radius)
        pg.draw.circle(canvas, (20, 20, 20), tuple(center), radius, 2)
        heading = float(scene["heading"])
        tip = self.to_pixels(robot + radius_m * np.array([math.cos(heading), math.sin(heading)]))
        pg.draw.line(canvas, (20, 20, 20), tuple(center), tuple(tip), 2)

    def _draw_text(self, canvas: Any, scene: Mapping[str, Any]) -> None:
        status = "collision" if scene.get("collision") else "goal" if scene.get("success") else ""
        step = scene.get("step")
        prefix = "" if step is None else f"step {int(step)}   "
        text = f"{prefix}t = {scene['time']:.1f} s   {status}".rstrip()
        canvas.blit(self.font.render(text, True, TEXT_COLOR), (8, 8))

    def scale_bar_length(self) -> float:
        """The scale bar's length [m]: the longest of :data:`SCALE_BAR_M` that fits."""
        fitting = [m for m in SCALE_BAR_M if self._length(m) <= SCALE_BAR_MAX_PX]
        return fitting[-1] if fitting else SCALE_BAR_M[0]

    def _draw_scale_bar(self, canvas: Any) -> None:
        pg = self.pygame
        metres = self.scale_bar_length()
        width = round(self._length(metres))
        x0, y = 12, self.size - 14
        pg.draw.line(canvas, TEXT_COLOR, (x0, y), (x0 + width, y), 3)
        for x in (x0, x0 + width):
            pg.draw.line(canvas, TEXT_COLOR, (x, y - 5), (x, y + 3), 2)
        label = self.small_font.render(f"{metres:g} m", True, TEXT_COLOR)
        canvas.blit(label, (x0 + (width - label.get_width()) // 2, y - 8 - label.get_height()))

    def _draw_legend(self, canvas: Any, scene: Mapping[str, Any]) -> None:
        """The key, top right: one swatch per kind of mark, titled with the forecaster's name."""
        pg = self.pygame
        forecaster = scene.get("forecaster")
        entries: list[tuple[str, str]] = [
            ("robot", "robot (heading line), its path"),
            ("goal", "goal (reach radius)"),
            ("human", "humans, fading trails"),
        ]
        if forecaster not in (None, "none"):
            frames = ", ".join(f"{0.4 * k:.1f}" for k in ELLIPSE_FRAMES)
            entries += [
                ("mean", "forecast means (12 x 0.4 s)"),
                ("ellipse", f"1-sigma ellipses at {frames} s"),
            ]
        if _wall_segments(scene["walls"]):
            entries.append(("wall", "walls"))
        title = f"forecaster: {forecaster if forecaster is not None else 'n/a'}"
        lines = [self.font.render(title, True, TEXT_COLOR)]
        lines += [self.small_font.render(text, True, TEXT_COLOR) for _, text in entries]
        row, swatch, pad = 18, 22, 6
        width = max(line.get_width() for line in lines) + swatch + 3 * pad
        height = pad * 2 + row * len(lines)
        x, y = self._legend_corner(scene, width, height)
        box = pg.Surface((width, height), pg.SRCALPHA)
        box.fill(LEGEND_BACKGROUND)
        canvas.blit(box, (x, y))
        pg.draw.rect(canvas, LEGEND_BORDER, (x, y, width, height), 1)
        canvas.blit(lines[0], (x + pad, y + pad))
        for k, ((kind, _), line) in enumerate(zip(entries, lines[1:], strict=True), start=1):
            top = y + pad + k * row
            centre = (x + pad + swatch // 2, top + row // 2 - 2)
            self._draw_swatch(canvas, kind, centre)
            canvas.blit(line, (x + 2 * pad + swatch, top + 1))
        self.legend_rect = (x, y, width, height)

    def _legend_corner(self, scene: Mapping[str, Any], width: int, height: int) -> tuple[int, int]:
        """Top-left pixel of the legend: the corner covering the fewest of goal, robot, humans."""
        marks = [np.asarray(scene["goal"]), np.asarray(scene["robot"])]
        weights = [10.0, 10.0]
        present = np.asarray(scene["human_present"], bool)
        for position in np.asarray(scene["humans"])[present]:
            marks.append(position)
            weights.append(1.0)
        pixels = self.to_pixels(np.stack(marks))
        margin, bottom = 8, self.size - height - 40  # above the scale bar
        corners = [
            (self.size - width - margin, margin),
            (self.size - width - margin, self.size - height - margin),
            (margin, 30),  # below the step and time
            (margin, bottom),
        ]

        def covered(corner: tuple[int, int]) -> float:
            x, y = corner
            inside = (
                (pixels[:, 0] > x - 20)
                & (pixels[:, 0] < x + width + 20)
                & (pixels[:, 1] > y - 20)
                & (pixels[:, 1] < y + height + 20)
            )
            return float(np.dot(inside, weights))

        return min(corners, key=covered)  # first of the least covered: top right by default

    def _draw_swatch(self, canvas: Any, kind: str, centre: tuple[int, int]) -> None:
        pg = self.pygame
        cx, cy = centre
        color = PALETTE[0]
        if kind == "robot":
            pg.draw.circle(canvas, ROBOT_COLOR, centre, 6)
            pg.draw.circle(canvas, (20, 20, 20), centre, 6, 2)
            pg.draw.line(canvas, (20, 20, 20), centre, (cx + 6, cy), 2)
        elif kind == "goal":
            pg.draw.circle(canvas, GOAL_COLOR, centre, 6, 2)
            pg.draw.line(canvas, GOAL_COLOR, (cx - 4, cy - 4), (cx + 4, cy + 4), 2)
            pg.draw.line(canvas, GOAL_COLOR, (cx - 4, cy + 4), (cx + 4, cy - 4), 2)
        elif kind == "human":
            pg.draw.line(canvas, _fade(color, 0.5), (cx - 10, cy), (cx - 3, cy), 2)
            pg.draw.circle(canvas, color, centre, 5)
            pg.draw.circle(canvas, (20, 20, 20), centre, 5, 1)
        elif kind == "mean":
            pg.draw.line(canvas, color, (cx - 10, cy), (cx + 10, cy), 1)
            for dx in (-8, -2, 4, 10):
                pg.draw.circle(canvas, color, (cx + dx, cy), 2)
        elif kind == "ellipse":
            pg.draw.ellipse(canvas, _fade(color, 0.8), (cx - 10, cy - 5, 20, 10))
            pg.draw.ellipse(canvas, _fade(color, 0.4), (cx - 10, cy - 5, 20, 10), 1)
        elif kind == "wall":
            pg.draw.line(canvas, WALL_COLOR, (cx - 10, cy), (cx + 10, cy), 3)

    def close(self) -> None:
        """Close the window (if any)."""
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None


def _fade(color: tuple[int, int, int], amount: float) -> tuple[int, int, int]:
    r, g, b = color
    br, bg, bb = BACKGROUND
    return (
        round(r + (br - r) * amount),
        round(g + (bg - g) * amount),
        round(b + (bb - b) * amount),
    )


def _wall_segments(walls: Any) -> list[np.ndarray]:
    """The simulation's walls as point arrays ([2, 2] segments, [K, 2] polygons)."""
    if walls is None:
        return []
    if isinstance(walls, np.ndarray):
        if walls.size == 0:
            return []
        return [w for w in walls.reshape(-1, 2, 2)]
    result = []
    for wall in walls:
        points = np.asarray(wall, dtype=np.float64).reshape(-1, 2)
        if points.shape[0] >= 2:
            result.append(points)
    return result
