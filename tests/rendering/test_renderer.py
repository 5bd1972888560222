from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np

import crowdnav_geo  # noqa: F401
from crowdnav_geo.rendering import save_gif
from crowdnav_geo.rendering.renderer import ROBOT_COLOR, ellipse_outline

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
