"""Planners and policies that use forecasts, and helpers to evaluate them on CrowdGeo."""

from crowdnav_geo.policies.evaluation import evaluate_planner, run_episode
from crowdnav_geo.policies.planners import (
    PLANNERS,
    Planner,
    available_planners,
    make_planner,
    register_planner,
)
from crowdnav_geo.policies.predictive_planner import (
    GoalSeekingPlanner,
    PredictivePlanner,
    PredictivePlannerConfig,
)

__all__ = [
    "PLANNERS",
    "GoalSeekingPlanner",
    "Planner",
    "PredictivePlanner",
    "PredictivePlannerConfig",
    "available_planners",
    "evaluate_planner",
    "make_planner",
    "register_planner",
    "run_episode",
]
