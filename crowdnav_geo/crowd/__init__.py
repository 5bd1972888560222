"""Pedestrian behaviours, scenario generators and the :class:`CrowdSimulation` facade."""

from crowdnav_geo.crowd.behavior import (
    BEHAVIORS,
    AgentState,
    GoalSeekingBehavior,
    HumanBehavior,
    SocialForceBehavior,
    make_behavior,
    register_behavior,
    simulated_behaviors,
)
from crowdnav_geo.crowd.config import (
    CrowdConfig,
    LayoutConfig,
    OrcaConfig,
    ReplayConfig,
    SocialForceConfig,
)
from crowdnav_geo.crowd.layout import ScenarioLayout, place_without_overlap, validate_layout
from crowdnav_geo.crowd.orca import OrcaBehavior, require_pyrvo
from crowdnav_geo.crowd.scenarios import (
    SCENARIOS,
    Scenario,
    available_scenarios,
    make_scenario,
    register_scenario,
)
from crowdnav_geo.crowd.simulation import CrowdSimulation, HumanStates, RobotStates
from crowdnav_geo.crowd.social_force import SocialForceModel
from crowdnav_geo.sim.world import Collision

__all__ = [
    "BEHAVIORS",
    "SCENARIOS",
    "AgentState",
    "Collision",
    "CrowdConfig",
    "CrowdSimulation",
    "GoalSeekingBehavior",
    "HumanBehavior",
    "HumanStates",
    "LayoutConfig",
    "OrcaBehavior",
    "OrcaConfig",
    "ReplayConfig",
    "RobotStates",
    "Scenario",
    "ScenarioLayout",
    "SocialForceBehavior",
    "SocialForceConfig",
    "SocialForceModel",
    "available_scenarios",
    "make_behavior",
    "make_scenario",
    "place_without_overlap",
    "register_behavior",
    "register_scenario",
    "require_pyrvo",
    "simulated_behaviors",
    "validate_layout",
]
