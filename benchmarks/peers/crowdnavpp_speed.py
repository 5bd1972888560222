"""CrowdNav++'s environments beside CrowdGeo with and without a predictor, in one run.

20 humans, one environment, random holonomic actions, ``step()`` timed alone (resets apart):

- CrowdNav++ (its ``crowd_nav/configs/config.py``: 0.25 s step, 20 ORCA humans through
  Python-RVO2, randomised goals and speeds, 5 m sensor range, phase ``test`` as for one env):
  ``CrowdSimVarNum`` (``predict_method`` ``none``), ``CrowdSimPred`` (``const_vel``) and
  ``CrowdSimPredRealGST``
  behind its ``VecPretextNormalize`` wrapper running the shipped GST network (5 steps of 0.25 s,
  every step) in a ``DummyVecEnv`` of one;
- ours at 20 humans: ``CrowdGeo-v0`` (0.4 s step = the forecaster frame, so a forecast every step)
  with ``none``, ``constant_velocity`` and ``gnn``; ``CrowdGeo-CrowdNavPP-v0`` (CrowdNav++'s
  protocol: 0.25 s, ORCA humans, forecasts refreshed on each 0.4 s frame) with ``gnn``.

Needs the CrowdNav++ checkout (``CROWDNAVPP_ROOT`` or ``--peers``) with its GST weights under
``gst_updated/results``, ``gym`` 0.15 and Python-RVO2; see ``benchmarks/peers/README.md``. Run:
``python benchmarks/peers/crowdnavpp_speed.py --out docs/results``.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch
from _peers import (
    DEFAULT_PEERS,
    add_to_path,
    alternate,
    load_line,
    markdown_table,
    median,
    paired_summary,
    peer_root,
    timed_steps,
    write_results,
)

from crowdnav_geo.scripting import command_line, output_folder, run_script, script_parser

#: This script, as the results quote it.
SCRIPT = "benchmarks/peers/crowdnavpp_speed.py"


def crowdnavpp_config(root: Path, method: str) -> Any:
    """CrowdNav++'s ``Config`` with ``sim.predict_method = method`` (its own consistency rules)."""
    add_to_path(root)
    argv, sys.argv = sys.argv, [sys.argv[0]]  # their config parses the command line
    try:
        from crowd_nav.configs.config import Config
    finally:
        sys.argv = argv
    config = Config()
    config.sim.predict_method = method
    config.env.use_wrapper = method == "inferred"
    config.training.device = "cpu"
    return config


def crowdnavpp_case(root: Path, method: str, seed: int) -> tuple[Any, float]:
    """(a timed-steps case, step length [s]) of CrowdNav++ with predictor ``method``."""
    if "bool" not in np.__dict__:  # their observation space names the alias numpy 1.24 removed
        np.bool = bool  # type: ignore[attr-defined]
    config = crowdnavpp_config(root, method)
    from crowd_sim.envs import CrowdSimPred, CrowdSimPredRealGST, CrowdSimVarNum

    logging.disable(logging.INFO)
    # as CrowdNav++ pairs them: no prediction is CrowdSimVarNum-v0, GST CrowdSimPredRealGST-v0
    kinds = {"none": CrowdSimVarNum, "const_vel": CrowdSimPred, "inferred": CrowdSimPredRealGST}
    env = kinds[method]()
    env.configure(config)
    env.thisSeed, env.nenv, env.phase = seed, 1, "test"
    env.seed(seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (1000, 2))
    count = [0]
    if method != "inferred":
        env.reset()

        def step() -> bool:
            count[0] += 1
            _, _, done, _ = env.step(actions[count[0] % 1000].copy())
            return bool(done)

        return timed_steps(step, lambda: env.reset()), config.env.time_step

    import gym
    from rl.vec_env.dummy_vec_env import DummyVecEnv
    from rl.vec_env.envs import VecPyTorch

    class TorchVecEnv(VecPyTorch):  # type: ignore[misc]
        """Their numpy-to-torch vector wrapper; this copy of it lacks the pass-through below."""

        def talk2Env_wait(self) -> Any:
            return self.venv.talk2Env_wait()

    from rl.vec_env.vec_pretext_normalize import VecPretextNormalize

    previous = os.getcwd()
    os.chdir(root)  # the wrapper finds the GST weights relative to the working directory
    # the GST checkpoint stores numpy scalars beside its weights: allow just those to load
    numpy_scalars = [np.core.multiarray.scalar, np.dtype, *vars(np.dtypes).values()]
    try:
        torch_env = TorchVecEnv(DummyVecEnv([lambda: gym.Wrapper(env)]), torch.device("cpu"))
        with torch.serialization.safe_globals([g for g in numpy_scalars if callable(g)]):
            venv = VecPretextNormalize(torch_env, ob=False, ret=False, config=config, test=True)
    finally:
        os.chdir(previous)
    last = [venv.reset()]
    tensors = torch.from_numpy(actions.astype(np.float32))[:, None]

    def step_gst() -> bool:
        # as their evaluation loop: hand the predictions to the env, then step (GST runs inside)
        count[0] += 1
        venv.talk2Env(last[0]["spatial_edges"][:, :, 2:].numpy())
        with torch.no_grad():
            last[0], _, _, _ = venv.step(tensors[count[0] % 1000])
        return False  # the vector env resets its env itself

    return timed_steps(step_gst, lambda: None), config.env.time_step


def crowdgeo_case(env_id: str, forecaster: str, seed: int) -> tuple[Any, float]:
    """(a timed-steps case, step length [s]) of one of our ids at 20 humans."""
    import gymnasium as gym

    config: dict[str, Any] = {"num_humans": 20, "forecast": {"name": forecaster}}
    env = gym.make(env_id, config=config).unwrapped
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (1000, 2)).astype(np.float32)
    count = [0]

    def step() -> bool:
        count[0] += 1
        _, _, terminated, truncated, _ = env.step(actions[count[0] % 1000])
        return bool(terminated or truncated)

    return timed_steps(step, lambda: env.reset()), env.config.dt  # type: ignore[attr-defined]


def build_parser() -> Any:
    """The script's options."""
    parser = script_parser(__doc__, out=True)
    parser.add_argument("--peers", type=Path, default=DEFAULT_PEERS, help="folder of checkouts")
    parser.add_argument("--steps", type=int, default=400, help="timed steps per repetition")
    parser.add_argument("--repeats", type=int, default=5, help="alternating repetitions")
    return parser


HEADER = [
    "env, predictor",
    "step [s]",
    "steps/s",
    "range",
    "sim s / s",
    "vs CrowdNav++ same predictor, per step",
    "per step, per-repetition ratios: median (range)",
    "per sim s",
]


def main() -> None:
    args = build_parser().parse_args()
    out = output_folder(args.out)
    root = peer_root("crowdnav_pp", args.peers)
    torch.set_num_threads(1)
    built = {
        "CrowdNav++, none": crowdnavpp_case(root, "none", 0),
        "CrowdGeo-v0, none": crowdgeo_case("CrowdGeo-v0", "none", 0),
        "CrowdNav++, const_vel": crowdnavpp_case(root, "const_vel", 0),
        "CrowdGeo-v0, constant_velocity": crowdgeo_case("CrowdGeo-v0", "constant_velocity", 0),
        "CrowdNav++, GST": crowdnavpp_case(root, "inferred", 0),
        "CrowdGeo-v0, gnn (every step)": crowdgeo_case("CrowdGeo-v0", "gnn", 0),
        "CrowdGeo-CrowdNavPP-v0, gnn": crowdgeo_case("CrowdGeo-CrowdNavPP-v0", "gnn", 0),
    }
    peers_of = {
        "none": "CrowdNav++, none",
        "constant_velocity": "CrowdNav++, const_vel",
        "const_vel": "CrowdNav++, const_vel",
        "gnn": "CrowdNav++, GST",
        "GST": "CrowdNav++, GST",
    }
    for case, _ in built.values():  # warm-up
        case(20)
    rates = alternate({k: v[0] for k, v in built.items()}, args.steps, args.repeats)
    load = load_line()
    rows = []
    for name, (_, dt) in built.items():
        rate = median(rates[name])
        predictor = name.split(", ")[1].split(" ")[0]
        peer = peers_of[predictor]
        peer_rate, peer_dt = median(rates[peer]), built[peer][1]
        rows.append(
            [
                name,
                f"{dt:g}",
                f"{rate:,.0f}",
                f"{min(rates[name]):,.0f}-{max(rates[name]):,.0f}",
                f"{rate * dt:,.0f}",
                f"{rate / peer_rate:.1f}x",
                paired_summary(rates[name], rates[peer], digits=1),
                f"{rate * dt / (peer_rate * peer_dt):.1f}x",
            ]
        )
    table = markdown_table(HEADER, rows)
    print(table)
    print(load)
    preamble = (
        f"`{command_line(SCRIPT)}`: 20 humans, one env, {args.repeats} alternating repetitions "
        f"of {args.steps} steps (medians; range beside; per-repetition ratios are timed back to "
        "back, so drifts in the machine's speed cancel within a pair), random holonomic "
        "actions, `step()` timed alone, 1 torch thread. Differences: CrowdNav++ steps 0.25 s "
        "with kinematic ORCA agents (a new RVO simulator per human per step), no contact "
        "physics, and predicts 5 "
        "steps of 0.25 s (GST: every step, through its vector-env wrapper, which also sorts and "
        "rewards on the predictions); CrowdGeo-v0 steps 0.4 s on pymunk with social-force "
        "humans and forecasts 12 frames of 0.4 s (4.8 s) every step; CrowdGeo-CrowdNavPP-v0 is "
        "CrowdNav++'s protocol (0.25 s, ORCA humans, randomised goals and speeds, 5 m sensor "
        "range) with the forecast refreshed on every 0.4 s frame."
    )
    write_results(
        out,
        "peers_crowdnavpp",
        "CrowdNav++ beside CrowdGeo, 20 humans",
        preamble,
        table,
        {"benchmark": "peers_crowdnavpp", "command": command_line(SCRIPT), "steps_per_s": rates},
    )


if __name__ == "__main__":
    run_script(main)
