"""CrowdGeo-v0 in a dozen lines: the predictive planner, the shipped GNN forecaster, one episode.

Run: ``python examples/env_quickstart.py`` (a few seconds). Prints the episode summary and saves
the frame at t = 6 s as ``env_frame.png`` in ``--out`` (``--out docs/results`` refreshes the
picture in the README).
"""

from __future__ import annotations

import gymnasium as gym
from PIL import Image

import crowdnav_geo  # noqa: F401  (registers CrowdGeo-v0)
from crowdnav_geo.io import atomic_path
from crowdnav_geo.policies import PredictivePlanner
from crowdnav_geo.scripting import output_folder, run_script, script_parser


def main() -> None:
    args = script_parser(__doc__, out=True).parse_args()
    out = output_folder(args.out) / "env_frame.png"
    env = gym.make("CrowdGeo-v0", render_mode="rgb_array")
    planner = PredictivePlanner()
    observation, info = env.reset(seed=2)
    frame, step = env.render(), 0
    while True:
        observation, _, terminated, truncated, info = env.step(planner.act(observation))
        step += 1
        if step <= 15:  # keep the frame at 6 s (or the last one of a shorter episode)
            frame = env.render()
        if terminated or truncated:
            break
    for key, value in info["episode_metrics"].items():
        print(f"{key:>22}: {value}")
    with atomic_path(out) as tmp:
        Image.fromarray(frame).save(tmp, format="PNG")
    print(f"wrote {out}")
    env.close()


if __name__ == "__main__":
    run_script(main)
