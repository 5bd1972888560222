"""SB3 feature extractors for CrowdGeo's ``crowd`` observation.

:class:`CrowdAttentionExtractor` embeds each of the K human slots (its state and its 12-frame
forecast) with a shared MLP, pools the embeddings with masked attention scored against the robot's
own embedding (in the spirit of CrowdNav's SARL), and concatenates the pooled crowd with the robot
features. Empty slots get no attention weight; with no human at all the crowd feature is zero.
With a residual action (``config.action.type = "residual"``) the base planner's action
(``base_action``) joins the robot features.

Example:
    >>> from stable_baselines3 import PPO
    >>> policy_kwargs = {"features_extractor_class": CrowdAttentionExtractor}
    >>> model = PPO("MultiInputPolicy", env, policy_kwargs=policy_kwargs)  # doctest: +SKIP
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from crowdnav_geo.envs.config import PRED_FRAMES
from crowdnav_geo.envs.observation import FORECAST_FEATURES, HUMAN_FEATURES


class CrowdAttentionExtractor(BaseFeaturesExtractor):
    """Masked attention over the K human slots, concatenated with the robot features.

    Args:
        observation_space: The ``crowd`` Dict space.
        hidden: Width of the per-human and robot embeddings.
    """

    def __init__(self, observation_space: gym.spaces.Dict, hidden: int = 64) -> None:
        super().__init__(observation_space, features_dim=2 * hidden)
        self.max_humans = int(gym.spaces.utils.flatdim(observation_space["human_mask"]))
        self.has_base = "base_action" in observation_space.spaces
        robot_dim = int(gym.spaces.utils.flatdim(observation_space["robot"]))
        if self.has_base:
            robot_dim += int(gym.spaces.utils.flatdim(observation_space["base_action"]))
        human_dim = len(HUMAN_FEATURES) + PRED_FRAMES * len(FORECAST_FEATURES)
        self.robot_net = nn.Sequential(nn.Linear(robot_dim, hidden), nn.ReLU())
        self.human_net = nn.Sequential(
            nn.Linear(human_dim + robot_dim, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
        )
        self.score = nn.Linear(2 * hidden, 1)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """Features [B, 2 * hidden] from a batch of observations."""
        robot = observations["robot"]  # [B, 8]
        if self.has_base:
            robot = torch.cat([robot, observations["base_action"]], dim=-1)  # [B, 10]
        batch, k = robot.shape[0], self.max_humans
        humans = observations["humans"].reshape(batch, k, -1)
        forecasts = observations["forecasts"].reshape(batch, k, -1)
        mask = observations["human_mask"] > 0.5  # [B, K]
        robot_embedding = self.robot_net(robot)  # [B, H]
        per_human = torch.cat([humans, forecasts, robot[:, None].expand(batch, k, -1)], dim=-1)
        embedding = self.human_net(per_human)  # [B, K, H]
        pair = torch.cat([embedding, robot_embedding[:, None].expand_as(embedding)], dim=-1)
        scores = self.score(pair).squeeze(-1).masked_fill(~mask, -1e9)  # [B, K]
        weights = torch.softmax(scores, dim=-1) * mask  # all-zero rows stay zero
        crowd = (weights[..., None] * embedding).sum(dim=1)
        return torch.cat([robot_embedding, crowd], dim=-1)
