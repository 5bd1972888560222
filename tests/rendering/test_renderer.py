from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np

import crowdnav_geo  # noqa: F401
from crowdnav_geo.rendering import save_gif
from crowdnav_geo.rendering.renderer import (
    BACKGROUND,
    ROBOT_COLOR,
    CrowdRenderer,
    ellipse_outline,
)

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def test_rgb_array_frames_show_the_scene(tmp_path):
    env = gym.make("CrowdGeo-v0", render_mode="rgb_array", config={"num_humans": 6})
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(5):
        env.step(np.array([0.0, 1.0], np.float32))
        frames.append(env.render())
    frame = frames[-1]
    assert frame.shape == (640, 640, 3) and frame.dtype == np.uint8
    assert (frame == np.array(ROBOT_COLOR, np.uint8)).all(axis=-1).sum() > 50  # the robot disc
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # humans, trails, ellipses, text
    assert not np.array_equal(frames[0], frames[-1])
    save_gif(tmp_path / "clip.gif", frames)
    assert (tmp_path / "clip.gif").read_bytes()[:6] == b"GIF89a"
    env.close()


def test_importing_the_env_does_not_import_pygame():
    code = (
        "import sys, gymnasium as gym, crowdnav_geo, crowdnav_geo.policies\n"
        "env = gym.make('CrowdGeo-v0', config={'forecast': {'name': 'constant_velocity'}})\n"
        "env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "heavy = [m for m in ('pygame', 'torch', 'stable_baselines3') if m in sys.modules]\n"
        "assert not heavy, f'imported without need: {heavy}'\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr


def test_ellipse_outline_follows_the_covariance():
    points = ellipse_outline(np.array([1.0, 2.0]), np.array([2.0, 0.5]), 0.0)
    offsets = points - [1.0, 2.0]
    assert np.abs(offsets[:, 0]).max() == np.float64(2.0)
    assert np.isclose(np.abs(offsets[:, 1]).max(), 0.5, atol=0.02)
    tilted = ellipse_outline(np.zeros(2), np.array([1.0, 1.0]), 0.9)
    major = tilted[np.argmax(np.linalg.norm(tilted, axis=1))]
    assert major[0] * major[1] > 0  # positive correlation tilts the ellipse along x = y


def test_human_mode_draws_to_a_window():
    env = gym.make("CrowdGeo-v0", render_mode="human", config={"forecast": {"name": "none"}})
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))  # human mode renders on every step
    assert env.render() is None
    env.close()


def test_gymnasium_render_check():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(
        "CrowdGeo-Doorway-v0",
        render_mode="rgb_array",
        config={"forecast": {"name": "constant_velocity"}},
    )
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def _scene(forecaster: str = "constant_velocity") -> dict:
    env = gym.make(
        "CrowdGeo-v0", render_mode="rgb_array", config={"forecast": {"name": forecaster}}
    )
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.array([0.0, 1.0], np.float32))
    scene = env.unwrapped.render_scene()  # type: ignore[attr-defined]
    env.close()
    return scene


def _frame(scene: dict, legend: bool = True) -> tuple[np.ndarray, CrowdRenderer]:
    renderer = CrowdRenderer("rgb_array", legend=legend)
    frame = renderer.render(scene)
    assert frame is not None
    return frame, renderer


def test_frames_carry_a_legend_scale_bar_step_and_the_forecasters_name():
    scene = _scene()
    assert scene["forecaster"] == "constant_velocity" and scene["step"] == 3
    plain, _ = _frame(scene, legend=False)
    keyed, renderer = _frame(scene)
    assert renderer.legend_rect is not None
    x, y, w, h = renderer.legend_rect
    assert w > 150 and h > 100  # title + 5 entries
    changed = (keyed != plain).any(axis=-1)
    assert changed[y : y + h, x : x + w].mean() > 0.3  # the legend's box, swatches and text
    size = keyed.shape[0]
    assert changed[size - 40 :, :150].any()  # the scale bar, bottom left
    assert renderer.scale_bar_length() in (0.5, 1.0, 2.0, 5.0)
    other, _ = _frame({**scene, "forecaster": "gnn"})
    assert (other[y : y + h, x : x + w] != keyed[y : y + h, x : x + w]).any()  # the name
    later, _ = _frame({**scene, "step": 17})
    assert (later[:30, :200] != keyed[:30, :200]).any()  # "step 17" instead of "step 3"


def test_legend_avoids_the_goal_and_the_robot():
    scene = _scene()
    _, renderer = _frame(scene)
    assert renderer.legend_rect is not None
    x, y, w, h = renderer.legend_rect
    for point in (scene["goal"], scene["robot"]):
        px, py = renderer.to_pixels(np.asarray(point))
        assert not (x <= px <= x + w and y <= py <= y + h)


def test_trails_break_where_a_pedestrian_left_and_reentered():
    trails = np.array([[[-3.0, 0.5]], [[-2.8, 0.5]], [[1e4, 1e4]], [[3.0, 0.5]], [[3.2, 0.5]]])
    scene = {
        "walls": None,
        "humans": np.array([[3.2, 0.5]]),
        "human_radii": np.array([0.3]),
        "human_present": np.array([True]),
        "trails": trails,
        "trail_present": np.array([[True], [True], [False], [True], [True]]),
        "robot": np.array([0.0, -4.0]),
        "robot_radius": 0.3,
        "heading": 0.0,
        "goal": np.array([0.0, 4.0]),
        "goal_tolerance": 0.3,
        "time": 0.0,
    }
    renderer = CrowdRenderer("rgb_array", legend=False)
    frame = renderer.render(scene)
    assert frame is not None
    for x in (-2.9, 3.1):  # the two walked pieces are drawn
        px, py = np.round(renderer.to_pixels(np.array([x, 0.5]))).astype(int)
        assert tuple(frame[py, px]) != BACKGROUND
    px, py = np.round(renderer.to_pixels(np.array([0.0, 0.5]))).astype(int)
    assert tuple(frame[py, px]) == BACKGROUND  # no line across the gap
