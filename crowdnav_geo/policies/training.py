"""Train and evaluate Stable-Baselines3 agents on CrowdGeo; save them as ``agents/<name>/``.

An agent folder holds ``model.zip`` (SB3's own format, loaded without unpickling arbitrary
objects beyond what SB3 stores) and ``card.json``: the exact env id and config it was trained on,
the seed, the command, library versions and the measured evaluation metrics.
"""

from __future__ import annotations

import platform
import shutil
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from crowdnav_geo._version import __version__
from crowdnav_geo.envs.metrics import aggregate_episodes, json_ready
from crowdnav_geo.errors import CheckpointError
from crowdnav_geo.io import atomic_path, atomic_write_json
from crowdnav_geo.policies.evaluation import run_episode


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
    """Train PPO (``MultiInputPolicy``) and write ``out_dir/model.zip`` and ``out_dir/card.json``.

    Args:
        out_dir: The agent folder (created; files are replaced atomically).
        env_id: Registered CrowdGeo id.
        config: EnvConfig overrides, recorded in the card.
        total_timesteps: PPO environment steps.
        seed: Seed of PPO, the env and the evaluation episodes (``seed + 10_000 + i``).
        eval_episodes: Episodes of the deterministic policy measured for the card.
        command: The command line that produced it, recorded in the card.
        n_envs: Parallel sub-envs; above 1 their forecasts share one forward pass per step
            (:class:`~crowdnav_geo.envs.sb3_vec_env.BatchedForecastDummyVecEnv`).
        extractor: None (SB3's default: flatten every key) or ``"attention"``
            (:class:`~crowdnav_geo.policies.extractors.CrowdAttentionExtractor`).

    Returns:
        The card.
    """
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    config = dict(config or {})
    env: Any
    if n_envs > 1:
        from crowdnav_geo.envs.sb3_vec_env import BatchedForecastDummyVecEnv

        env = BatchedForecastDummyVecEnv(n_envs, env_id=env_id, config=config)
    else:
        env = gym.make(env_id, config=config)
    policy_kwargs: dict[str, Any] = {}
    if extractor == "attention":
        from crowdnav_geo.policies.extractors import CrowdAttentionExtractor

        policy_kwargs["features_extractor_class"] = CrowdAttentionExtractor
    elif extractor is not None:
        raise ValueError(f"unknown extractor {extractor!r}; valid: None, 'attention'")
    model = PPO(
        "MultiInputPolicy", env, seed=seed, device="cpu", verbose=0, policy_kwargs=policy_kwargs
    )
    start = time.perf_counter()
    model.learn(total_timesteps=total_timesteps)
    train_seconds = time.perf_counter() - start
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        model.save(Path(tmp) / "model.zip")
        with atomic_path(out / "model.zip") as target:
            shutil.copyfile(Path(tmp) / "model.zip", target)
    metrics = evaluate_model(model, env_id, config, eval_episodes, seed + 10_000)
    card = {
        "env_id": env_id,
        "config": config,
        "algorithm": "PPO",
        "policy": "MultiInputPolicy",
        "seed": seed,
        "n_envs": n_envs,
        "extractor": extractor,
        "total_timesteps": total_timesteps,
        "train_seconds": train_seconds,
        "command": command,
        "versions": _versions(),
        "eval": {
            "episodes": eval_episodes,
            "first_seed": seed + 10_000,
            "metrics": json_ready(metrics),
        },
    }
    atomic_write_json(out / "card.json", card)
    env.close()
    return card


def evaluate_model(
    model: Any, env_id: str, config: Mapping[str, Any], episodes: int, first_seed: int
) -> dict[str, float]:
    """Aggregate metrics of ``model``'s deterministic policy over ``episodes`` episodes."""
    env = gym.make(env_id, config=dict(config))

    def policy(observation: Any) -> Any:
        return model.predict(observation, deterministic=True)[0]

    summaries = [run_episode(env, policy, seed=first_seed + i) for i in range(episodes)]
    env.close()
    return aggregate_episodes(summaries)


def load_agent(agent_dir: str | Path) -> tuple[Any, dict[str, Any]]:
    """Load ``agent_dir/model.zip`` and its card; the card's env id must be registered.

    Raises:
        CheckpointError: Missing files or a card without ``env_id``.
    """
    import json

    from stable_baselines3 import PPO

    folder = Path(agent_dir)
    card_path, model_path = folder / "card.json", folder / "model.zip"
    for path in (card_path, model_path):
        if not path.is_file():
            raise CheckpointError(f"{path}: missing (an agent folder holds model.zip + card.json)")
    card = json.loads(card_path.read_text(encoding="utf-8"))
    if "env_id" not in card:
        raise CheckpointError(f"{card_path}: no 'env_id' key")
    gym.spec(card["env_id"])
    custom = {}
    if card.get("extractor") == "attention":  # the class must be importable to rebuild the policy
        from crowdnav_geo.policies.extractors import CrowdAttentionExtractor

        custom = {"policy_kwargs": {"features_extractor_class": CrowdAttentionExtractor}}
    model = PPO.load(model_path, device="cpu", custom_objects=custom)
    return model, card
