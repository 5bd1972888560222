"""Planners and policies that use forecasts, and helpers to evaluate them on CrowdGeo."""

from crowdnav_geo.policies.evaluation import evaluate_planner, run_episode
from crowdnav_geo.policies.predictive_planner import (
    PLANNERS,
    GoalSeekingPlanner,
    PredictivePlanner,
    PredictivePlannerConfig,
    make_planner,
)

__all__ = [
    "PLANNERS",
    "GoalSeekingPlanner",
    "PredictivePlanner",
    "PredictivePlannerConfig",
    "evaluate_planner",
    "make_planner",
    "run_episode",
]
