"""Train Stable-Baselines3 agents on CrowdGeo and save them as ``agents/<name>/``.

An agent folder holds ``model.zip`` (SB3's own format, loaded without unpickling arbitrary
objects beyond what SB3 stores) and ``card.json``: the exact env id and config it was trained on,
its forecaster, the seed, the shell command, library versions, the wall-clock training time and
the test-set table. ``checkpoints/`` holds the newest resumable checkpoint and ``tb/`` the
TensorBoard logs.
"""

from __future__ import annotations

import json
import platform
import shlex
import shutil
import tempfile
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from crowdnav_geo._version import __version__
from crowdnav_geo.errors import CheckpointError
from crowdnav_geo.io import atomic_path, atomic_write_json


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    return {
        "crowdnav_geo": __version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


#: Algorithms ``train_agent`` trains (SB3 class names).
ALGORITHMS = {"ppo": "PPO", "sac": "SAC"}
#: Where agent names are looked up: ``agents/<name>/`` of the checkout.
AGENTS_DIR = Path(__file__).resolve().parents[2] / "agents"
CHECKPOINT_DIR = "checkpoints"


def _algorithm_class(algo: str) -> Any:
    import stable_baselines3

    from crowdnav_geo.registry import lookup

    return getattr(stable_baselines3, lookup("algorithm", algo, ALGORITHMS))


def _make_env(env_id: str, config: Mapping[str, Any], n_envs: int, workers: int) -> Any:
    """The training VecEnv: in this process (``workers`` 1) or split over worker processes."""
    if workers > 1:
        from crowdnav_geo.envs.sb3_subproc_vec_env import BatchedForecastSubprocVecEnv

        return BatchedForecastSubprocVecEnv(n_envs, workers, env_id=env_id, config=config)
    from crowdnav_geo.envs.sb3_vec_env import BatchedForecastDummyVecEnv

    return BatchedForecastDummyVecEnv(n_envs, env_id=env_id, config=config)


def _policy_kwargs(extractor: str | None) -> dict[str, Any]:
    if extractor is None:
        return {}
    if extractor == "attention":
        from crowdnav_geo.policies.extractors import CrowdAttentionExtractor

        return {"features_extractor_class": CrowdAttentionExtractor}
    raise CheckpointError(f"unknown extractor {extractor!r}; valid: None, 'attention'")


def _save_model(model: Any, path: Path) -> None:
    """``model.save`` into ``path`` atomically (SB3 writes the zip itself)."""
    with tempfile.TemporaryDirectory() as tmp:
        model.save(Path(tmp) / "model.zip")
        with atomic_path(path) as target:
            shutil.copyfile(Path(tmp) / "model.zip", target)


def _latest_checkpoint(folder: Path) -> tuple[Path, int] | None:
    best: tuple[Path, int] | None = None
    for path in folder.glob("step_*.zip"):
        try:
            steps = int(path.stem.split("_", 1)[1])
        except ValueError:
            continue
        if best is None or steps > best[1]:
            best = (path, steps)
    return best


def _callbacks(
    out: Path, every: int, total: int, done: int, progress: bool, deadline: float | None = None
) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback

    class Periodic(BaseCallback):
        """Atomic resumable checkpoints every ``every`` env steps, a tqdm bar, and a deadline."""

        def __init__(self) -> None:
            super().__init__()
            self.next_save = (done // every + 1) * every if every > 0 else None
            self.bar: Any = None
            self.stopped_early = False

        def _on_training_start(self) -> None:
            if progress:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, initial=done, unit="step", desc="training")

        def _on_step(self) -> bool:
            steps = self.model.num_timesteps
            if self.bar is not None:
                self.bar.update(steps - self.bar.n)
            if self.next_save is not None and steps >= self.next_save:
                _save_model(self.model, out / CHECKPOINT_DIR / f"step_{steps}.zip")
                for old in (out / CHECKPOINT_DIR).glob("step_*.zip"):
                    if old.name != f"step_{steps}.zip":
                        old.unlink(missing_ok=True)
                self.next_save += every
            if deadline is not None and time.perf_counter() >= deadline:
                self.stopped_early = True
                return False  # SB3 ends learn(); the caller saves the model
            return True

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return [Periodic()]


def train_agent(
    out_dir: str | Path,
    *,
    algo: str = "ppo",
    env_id: str = "CrowdGeo-CrowdNav-v0",
    config: Mapping[str, Any] | None = None,
    total_timesteps: int = 200_000,
    seed: int = 0,
    forecaster: str | None = None,
    n_envs: int = 8,
    workers: int = 1,
    extractor: str | None = "attention",
    eval_episodes: int = 500,
    eval_seed: int | None = None,
    checkpoint_every: int = 50_000,
    progress: bool = True,
    tensorboard: bool = True,
    command: str = "",
    algo_kwargs: Mapping[str, Any] | None = None,
    max_seconds: float | None = None,
) -> dict[str, Any]:
    """Train an SB3 agent on ``env_id``; write ``out_dir/model.zip`` and ``out_dir/card.json``.

    Sub-envs run in one :class:`~crowdnav_geo.envs.sb3_vec_env.BatchedForecastDummyVecEnv`, so the
    forecaster makes one batched forward pass per step (with ``workers > 1``: a
    :class:`~crowdnav_geo.envs.sb3_subproc_vec_env.BatchedForecastSubprocVecEnv`, one such pass per
    share; the same rollouts). Every ``checkpoint_every`` env steps the
    model is saved atomically to ``out_dir/checkpoints/step_<N>.zip``; a later call with the same
    ``out_dir`` resumes from the newest one (PPO exactly; SAC without its replay buffer).

    Args:
        out_dir: The agent folder (created).
        algo: ``"ppo"`` or ``"sac"``.
        env_id: Registered CrowdGeo id.
        config: EnvConfig overrides (e.g. a ``--config`` TOML's contents), recorded in the card.
        total_timesteps: Environment steps in total (summed over sub-envs).
        seed: Seed of the algorithm and the sub-envs.
        forecaster: Sets ``config["forecast"]["name"]`` (None: the config's or the id's).
        n_envs: Sub-envs.
        workers: Processes the sub-envs are spread over (1: all in this process).
        extractor: None (SB3's flatten-everything) or ``"attention"``
            (:class:`~crowdnav_geo.policies.extractors.CrowdAttentionExtractor`).
        eval_episodes: Test episodes of the deterministic policy for the card (0: none).
        eval_seed: First test seed (None: the id's fixed test set, see
            :func:`~crowdnav_geo.policies.evaluation.first_test_seed`).
        checkpoint_every: Env steps between checkpoints (0: none).
        progress: Show a tqdm progress bar.
        tensorboard: Log to ``out_dir/tb`` (needs the ``tensorboard`` extra).
        command: The shell command that produced it, recorded in the card.
        algo_kwargs: Extra keyword arguments of the SB3 algorithm; its ``policy_kwargs`` are
            merged with the extractor's.
        max_seconds: Wall-clock training budget [s], counting earlier runs of a resumed folder;
            training stops at the first step past it (the card records the steps reached).

    Returns:
        The card.

    Raises:
        ConfigError: An unknown algorithm, env id or config key; ``total_timesteps < 1``;
            ``n_envs < 1`` or ``workers`` outside ``[1, n_envs]``.
    """
    import torch

    from crowdnav_geo.errors import ConfigError
    from crowdnav_geo.policies.evaluation import evaluate_policy

    torch.set_num_threads(1)
    cls = _algorithm_class(algo)
    if total_timesteps < 1:
        raise ConfigError(f"total_timesteps must be >= 1, got {total_timesteps}")
    if n_envs < 1:
        raise ConfigError(f"n_envs must be >= 1, got {n_envs}")
    if not 1 <= workers <= n_envs:
        raise ConfigError(f"workers must be in [1, n_envs = {n_envs}], got {workers}")
    config_dict: dict[str, Any] = json.loads(json.dumps(dict(config or {})))
    config = config_dict
    if forecaster is not None:
        config.setdefault("forecast", {})["name"] = forecaster
    gym.spec(env_id)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = _make_env(env_id, config, n_envs, workers)
    env.seed(seed)
    kwargs = dict(algo_kwargs or {})
    policy_kwargs = {**_policy_kwargs(extractor), **dict(kwargs.pop("policy_kwargs", {}) or {})}
    if tensorboard:
        _require_tensorboard()
        kwargs.setdefault("tensorboard_log", str(out / "tb"))
    resume = _latest_checkpoint(out / CHECKPOINT_DIR)
    done = 0
    if resume is not None:
        model = cls.load(resume[0], env=env, device="cpu", custom_objects=_custom(extractor))
        done = model.num_timesteps
    else:
        model = cls(
            "MultiInputPolicy",
            env,
            seed=seed,
            device="cpu",
            verbose=0,
            policy_kwargs=policy_kwargs,
            **kwargs,
        )
    start = time.perf_counter()
    previous_seconds = _read_json(out / CHECKPOINT_DIR / "time.json").get("seconds", 0.0)
    deadline = None if max_seconds is None else start + max_seconds - previous_seconds
    callbacks = _callbacks(out, checkpoint_every, total_timesteps, done, progress, deadline)
    model.learn(
        total_timesteps=max(0, total_timesteps - done),
        reset_num_timesteps=resume is None,
        callback=callbacks,
        tb_log_name=algo,
    )
    train_seconds = previous_seconds + time.perf_counter() - start
    atomic_write_json(out / CHECKPOINT_DIR / "time.json", {"seconds": train_seconds})
    env.close()
    _save_model(model, out / "model.zip")
    card: dict[str, Any] = {
        "env_id": env_id,
        "config": config,
        "forecaster": _forecaster_of(env_id, config),
        "algorithm": ALGORITHMS[algo],
        "policy": "MultiInputPolicy",
        "seed": seed,
        "n_envs": n_envs,
        "workers": workers,
        "extractor": extractor,
        "total_timesteps": total_timesteps,
        "timesteps_done": int(model.num_timesteps),
        "stopped_at_time_limit": bool(callbacks[0].stopped_early),
        "max_seconds": max_seconds,
        "algo_kwargs": dict(algo_kwargs or {}),
        "train_seconds": train_seconds,
        "resumed_from_step": done,
        "command": command,
        "versions": _versions(),
        "observation_space": _space_summary(model.observation_space),
    }
    base = base_planner_config(env_id, config)
    if base is not None:
        card["base_planner_config"] = base
    if eval_episodes > 0:
        atomic_write_json(out / "card.json", {**card, "eval": None})
        result = evaluate_policy(
            out, env_id, episodes=eval_episodes, seed=eval_seed, progress=progress
        )
        card["eval"] = {k: v for k, v in result.items() if k != "per_episode"}
        agent = ["--agent", _shown_path(out), "--env", env_id]
        test_set = ["--episodes", str(eval_episodes), "--seed", str(result["first_seed"])]
        card["eval"]["command"] = shlex.join(["crowdgeo", "policy", "evaluate", *agent, *test_set])
    else:
        card["eval"] = None
    atomic_write_json(out / "card.json", card)
    return card


def train_ppo(
    out_dir: str | Path,
    *,
    env_id: str = "CrowdGeo-v0",
    config: Mapping[str, Any] | None = None,
    total_timesteps: int = 50_000,
    seed: int = 0,
    eval_episodes: int = 20,
    command: str = "",
    n_envs: int = 1,
    extractor: str | None = None,
) -> dict[str, Any]:
    """:func:`train_agent` with PPO and none of its extras (the earlier example's defaults).

    No progress bar, TensorBoard or checkpoints; evaluated on ``eval_episodes`` episodes from seed
    ``seed + 10_000``.
    """
    return train_agent(
        out_dir,
        algo="ppo",
        env_id=env_id,
        config=config,
        total_timesteps=total_timesteps,
        seed=seed,
        n_envs=n_envs,
        extractor=extractor,
        eval_episodes=eval_episodes,
        eval_seed=seed + 10_000,
        checkpoint_every=0,
        progress=False,
        tensorboard=False,
        command=command,
    )


def _shown_path(folder: Path) -> str:
    """``folder`` relative to the checkout when inside it (as the card's commands show it)."""
    try:
        return str(folder.resolve().relative_to(AGENTS_DIR.parent))
    except ValueError:
        return str(folder)


def _require_tensorboard() -> None:
    """Raise a clear error naming the extra when TensorBoard logging cannot work."""
    from crowdnav_geo.errors import MissingDependencyError

    try:
        import tensorboard  # noqa: F401
    except ImportError as error:
        raise MissingDependencyError(
            'TensorBoard logging needs tensorboard: pip install "crowdnav-geo[tensorboard]" '
            "(or pass --no-tensorboard)"
        ) from error


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
        return data
    except (OSError, ValueError):
        return {}


def _custom(extractor: str | None) -> dict[str, Any]:
    kwargs = _policy_kwargs(extractor)
    return {"policy_kwargs": kwargs} if kwargs else {}


def _forecaster_of(env_id: str, config: Mapping[str, Any]) -> str:
    from crowdnav_geo.envs.config import make_env_config

    preset = gym.spec(env_id).kwargs.get("preset", "circle_crossing")
    return make_env_config(preset, config).forecast.name


def base_planner_config(env_id: str, config: Mapping[str, Any]) -> dict[str, Any] | None:
    """The residual action's base planner and its config fields, else None (not residual)."""
    import dataclasses

    from crowdnav_geo.envs.config import make_env_config
    from crowdnav_geo.policies.planners import make_planner

    preset = gym.spec(env_id).kwargs.get("preset", "circle_crossing")
    action = make_env_config(preset, config).action
    if action.type != "residual":
        return None
    planner = make_planner(action.base_planner, **action.base_planner_options)
    planner_config: Any = getattr(planner, "config", None)
    is_instance = dataclasses.is_dataclass(planner_config) and not isinstance(planner_config, type)
    fields: dict[str, Any] = dataclasses.asdict(planner_config) if is_instance else {}
    return {"name": action.base_planner, **fields}


def same_base_planner(trained: Mapping[str, Any], current: Mapping[str, Any]) -> bool:
    """Whether a card's base planner config matches this version's (:func:`base_planner_config`).

    A field missing from the card was added after the agent was trained; it matches when this
    version leaves it at its default (a new term that is off by default changes nothing).
    """
    from crowdnav_geo.policies.planners import make_planner

    if trained.get("name") != current.get("name"):
        return False
    defaults: Any = getattr(make_planner(str(current["name"])), "config", None)
    for key, value in current.items():
        if key in trained:
            if trained[key] != value:
                return False
        elif defaults is None or getattr(defaults, key, object()) != value:
            return False
    return set(trained) <= set(current)


def _space_summary(space: Any) -> dict[str, list[int]]:
    return {key: list(sub.shape) for key, sub in space.spaces.items()}


def find_agent(name_or_path: str | Path) -> Path | None:
    """The agent folder ``name_or_path`` (a path, or a name under ``agents/``), if it exists."""
    path = Path(name_or_path)
    for folder in (path, AGENTS_DIR / str(name_or_path)):
        if folder.is_dir() and ((folder / "card.json").exists() or (folder / "model.zip").exists()):
            return folder
    return None


def read_card(agent_dir: str | Path) -> dict[str, Any]:
    """The agent's ``card.json``, checked for the keys evaluation needs.

    Raises:
        CheckpointError: Missing or unreadable card, or one without ``env_id``.
    """
    folder = Path(agent_dir)
    card_path, model_path = folder / "card.json", folder / "model.zip"
    for path in (card_path, model_path):
        if not path.is_file():
            raise CheckpointError(f"{path}: missing (an agent folder holds model.zip + card.json)")
    try:
        card: dict[str, Any] = json.loads(card_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise CheckpointError(f"{card_path}: not a readable JSON card ({error})") from error
    if not isinstance(card, dict) or "env_id" not in card:
        raise CheckpointError(f"{card_path}: no 'env_id' key")
    return card


def load_agent(agent_dir: str | Path) -> tuple[Any, dict[str, Any]]:
    """Load ``agent_dir/model.zip`` with the SB3 algorithm its card names, and the card.

    Sets ``torch.set_num_threads(1)``, as training does: the policy is a small network, which
    runs fastest on one thread, and its actions then do not depend on the machine's core count.

    Raises:
        CheckpointError: Missing files, a card without ``env_id`` or naming an unregistered one,
            or a ``model.zip`` that is not a loadable SB3 archive (corrupt or truncated).
    """
    import zipfile

    folder = Path(agent_dir)
    card = read_card(folder)
    if card["env_id"] not in gym.registry:
        raise CheckpointError(f"{folder}: its card names the unknown env id {card['env_id']!r}")
    algo = str(card.get("algorithm", "PPO")).lower()
    if algo not in ALGORITHMS:
        raise CheckpointError(f"{folder}: its card names the unknown algorithm {algo!r}")
    cls = _algorithm_class(algo)
    model_path = folder / "model.zip"
    if not zipfile.is_zipfile(model_path):
        raise CheckpointError(f"{model_path}: not a zip archive (corrupt or truncated model)")
    import torch

    torch.set_num_threads(1)
    try:
        model = cls.load(model_path, device="cpu", custom_objects=_custom(card.get("extractor")))
    except Exception as error:  # SB3 raises many kinds on a damaged archive
        raise CheckpointError(f"{model_path}: cannot load the model ({error})") from error
    return model, card


def agent_policy(
    agent_dir: str | Path, env_id: str, overrides: Mapping[str, Any] | None = None
) -> tuple[Any, dict[str, Any]]:
    """The deterministic ``observation -> action`` of an agent, checked against ``env_id``.

    Every check runs before any env step: the card's env id, its forecaster against the one
    ``overrides`` asks for, and the model's observation space against the env's.

    Raises:
        CheckpointError: A missing/corrupt agent or a mismatch (the message names both sides).
    """
    from crowdnav_geo.envs.config import make_env_config

    folder = Path(agent_dir)
    model, card = load_agent(folder)
    if card["env_id"] != env_id:
        raise CheckpointError(
            f"{folder}: trained on {card['env_id']!r}, not {env_id!r} (pass --env {card['env_id']})"
        )
    config = {**card.get("config", {}), **dict(overrides or {})}
    preset = gym.spec(env_id).kwargs.get("preset", "circle_crossing")
    trained = make_env_config(preset, card.get("config", {})).forecast.name
    wanted = make_env_config(preset, config).forecast.name
    if trained != wanted:
        raise CheckpointError(
            f"{folder}: trained with the {trained!r} forecaster, asked to run with {wanted!r}"
        )
    trained_base = card.get("base_planner_config")
    current_base = base_planner_config(env_id, config)
    if trained_base is not None and (
        current_base is None or not same_base_planner(trained_base, current_base)
    ):
        warnings.warn(
            f"{folder}: its base planner's config differs from this version's "
            f"({trained_base}); the agent was trained on the one in its card",
            stacklevel=2,
        )
    probe = gym.make(env_id, config=config)
    try:
        if _space_summary(probe.observation_space) != _space_summary(model.observation_space):
            raise CheckpointError(
                f"{folder}: the model's observation space {_space_summary(model.observation_space)}"
                f" differs from {env_id}'s {_space_summary(probe.observation_space)}"
            )
    finally:
        probe.close()

    def act(observation: Any) -> Any:
        return model.predict(observation, deterministic=True)[0]

    return act, card
