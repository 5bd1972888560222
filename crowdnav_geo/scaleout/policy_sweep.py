"""``crowdgeo policy sweep``: a grid of agent trainings (algorithm x forecaster x seed) as trials.

Each grid point is one :class:`~crowdnav_geo.scaleout.Trial` writing an agent folder
``<out>/<algo>-<forecaster>-seed<k>/`` (``model.zip`` + ``card.json``), so a sweep runs on local
processes or a Ray cluster, resumes when interrupted and skips the agents already trained. The
cards gather into ``<out>/sweep.json``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from crowdnav_geo.errors import ConfigError
from crowdnav_geo.io import atomic_write_json
from crowdnav_geo.scaleout.cli import add_backend_arguments, backend_kwargs
from crowdnav_geo.scaleout.trial import Trial, TrialOutcome
from crowdnav_geo.scripting import HelpFormatter

#: The trial function of a grid point (:func:`train_agent_trial`).
TRAIN_FUNC = "crowdnav_geo.scaleout.policy_sweep:train_agent_trial"
SUMMARY_FILE = "sweep.json"


def sweep_trials(
    out_dir: str | Path,
    algos: Sequence[str],
    forecasters: Sequence[str],
    seeds: Sequence[int],
    *,
    func: str = TRAIN_FUNC,
    **common: Any,
) -> list[Trial]:
    """The grid ``algos x forecasters x seeds`` as trials of ``func``.

    Args:
        out_dir: Parent of the agent folders.
        algos: Algorithm names (as ``func`` knows them, e.g. ``"ppo"``).
        forecasters: Forecaster registry names for the env (``config.forecast.name``).
        seeds: Training seeds.
        func: ``module:function`` called as ``func(algo=, forecaster=, seed=, output_dir=,
            **common)``.
        **common: JSON-able keyword arguments shared by every grid point.

    Raises:
        ConfigError: An empty axis or a repeated value on one.
    """
    for name, axis in (("algos", algos), ("forecasters", forecasters), ("seeds", seeds)):
        if not axis:
            raise ConfigError(f"policy sweep: {name} is empty")
        if len(set(axis)) != len(axis):
            raise ConfigError(f"policy sweep: {name} repeats a value: {list(axis)}")
    return [
        Trial(
            key=f"{algo}/{forecaster}/seed{seed}",
            func=func,
            kwargs={"algo": algo, "forecaster": forecaster, "seed": seed, **common},
            output_dir=str(Path(out_dir) / f"{algo}-{forecaster}-seed{seed}"),
        )
        for algo in algos
        for forecaster in forecasters
        for seed in seeds
    ]


def train_agent_trial(
    output_dir: str,
    algo: str,
    forecaster: str,
    seed: int,
    env_id: str = "CrowdGeo-CrowdNav-v0",
    config: Mapping[str, Any] | None = None,
    total_timesteps: int = 200_000,
    n_envs: int = 8,
    eval_episodes: int = 500,
    command: str = "",
) -> dict[str, Any]:
    """Train one agent of the grid into ``output_dir`` (quietly, no TensorBoard); its card.

    :func:`~crowdnav_geo.policies.training.train_agent` with the env's forecaster set to
    ``forecaster``; an interrupted trial resumes from its last checkpoint.
    """
    import crowdnav_geo  # noqa: F401  (registers the env ids in this worker)
    from crowdnav_geo.policies.training import train_agent

    return train_agent(
        output_dir,
        algo=algo,
        env_id=env_id,
        config=config,
        total_timesteps=total_timesteps,
        seed=seed,
        forecaster=forecaster,
        n_envs=n_envs,
        eval_episodes=eval_episodes,
        progress=False,
        tensorboard=False,
        command=command,
    )


def write_summary(out_dir: str | Path, outcomes: Sequence[TrialOutcome]) -> Path:
    """Gather the finished trials' cards into ``out_dir/sweep.json`` (atomically)."""
    path = Path(out_dir) / SUMMARY_FILE
    atomic_write_json(
        path,
        {
            "trials": [
                {"key": o.key, "folder": Path(o.output_dir).name, "card": o.result}
                for o in outcomes
                if o.status != "failed"
            ],
            "failed": [o.key for o in outcomes if o.status == "failed"],
        },
    )
    return path


def add_sweep_parser(commands: Any) -> None:
    """Attach ``sweep`` to the ``policy`` command group's sub-parsers."""
    sweep = commands.add_parser(
        "sweep",
        help="train a grid of agents (algorithm x forecaster x seed), locally or on Ray",
        description="Train every agent of the grid that has no card under --out (one trial per "
        "agent, 1 CPU each), then gather the cards into --out/sweep.json. Interrupted sweeps "
        "resume; trained agents are skipped.",
        formatter_class=HelpFormatter,
    )
    sweep.add_argument("--out", required=True, help="parent folder of the agent folders")
    sweep.add_argument(
        "--algos", nargs="+", default=["ppo"], choices=("ppo", "sac"), help="algorithms swept"
    )
    sweep.add_argument("--forecasters", nargs="+", default=["gnn"], help="env forecasters")
    sweep.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="training seeds")
    sweep.add_argument("--env", default="CrowdGeo-CrowdNav-v0", help="environment id")
    sweep.add_argument("--config", default=None, help="scenario TOML file of EnvConfig overrides")
    sweep.add_argument("--timesteps", type=int, default=200_000, help="env steps per agent")
    sweep.add_argument("--n-envs", type=int, default=8, help="sub-envs per agent")
    sweep.add_argument("--eval-episodes", type=int, default=500, help="test episodes per card")
    sweep.add_argument(
        "--trial-func",
        default=TRAIN_FUNC,
        help="module:function run per grid point, as func(algo=, forecaster=, seed=, "
        "output_dir=, env_id=, config=, total_timesteps=, n_envs=, eval_episodes=, command=)",
    )
    sweep.add_argument("--rerun", action="store_true", help="retrain agents already trained")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_backend_arguments(sweep)
    sweep.set_defaults(func=run_sweep_command)


def run_sweep_command(args: argparse.Namespace) -> int:
    """Handler of ``crowdgeo policy sweep``; exit code 1 when a trial failed."""
    from crowdnav_geo.policies.cli import _config as scenario_config
    from crowdnav_geo.scaleout.runner import run_trials

    for option, value, least in (
        ("--timesteps", args.timesteps, 1),
        ("--n-envs", args.n_envs, 1),
        ("--eval-episodes", args.eval_episodes, 0),
    ):
        if value < least:
            raise ConfigError(f"{option} must be >= {least}, got {value}")
    trials = sweep_trials(
        args.out,
        args.algos,
        args.forecasters,
        args.seeds,
        func=args.trial_func,
        env_id=args.env,
        config=scenario_config(args.config),
        total_timesteps=args.timesteps,
        n_envs=args.n_envs,
        eval_episodes=args.eval_episodes,
        command=shlex.join(["crowdgeo", *sys.argv[1:]]),
    )
    outcomes = run_trials(
        trials,
        progress=not args.no_progress,
        rerun=args.rerun,
        raise_on_failure=False,
        **backend_kwargs(args),
    )
    path = write_summary(args.out, outcomes)
    if args.json:
        print(path.read_text(encoding="utf-8"), end="")
    else:
        for outcome in outcomes:
            line = f"{outcome.key}: {outcome.status}"
            if outcome.status == "done":
                line += f" in {outcome.seconds:.1f} s on {outcome.host}"
            print(line)
        print(f"summary: {path}")
    failed = [o for o in outcomes if o.status == "failed"]
    for outcome in failed:
        print(f"{outcome.key} failed:\n{outcome.error}", file=sys.stderr)
    return 1 if failed else 0
