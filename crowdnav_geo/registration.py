"""Gymnasium registration of every crowdnav-geo environment id.

Each id is registered once, at ``import crowdnav_geo``; a second call is a no-op. The entry points
are strings, so registering imports neither torch nor pymunk.

The two protocol ids reproduce the test protocols of the navigation anchors, read from their
configuration files:

``CrowdGeo-CrowdNav-v0`` (preset ``crowdnav``): github.com/vita-epfl/CrowdNav
``crowd_nav/configs/env.config`` (commit b8d7979): 5 ORCA humans (radius 0.3 m, v_pref 1 m/s,
attributes not randomised) crossing a circle of radius 4 m, the robot invisible to them, holonomic,
radius 0.3 m, v_pref 1 m/s, time step 0.25 s, time limit 25 s, 500 test episodes.

``CrowdGeo-CrowdNavPP-v0`` (preset ``crowdnav_pp``): github.com/Shuijing725/
CrowdNav_Prediction_AttnGraph ``crowd_nav/configs/config.py`` (commit c24d1ed): 20 ORCA humans
(safety space 0.15 m, v_pref drawn from U(0.5, 1.5) m/s, random goal changes with chance 0.5)
on a circle of radius 6 sqrt(2) m in the 12 m x 12 m arena (``arena_size = 6``), the robot
invisible, holonomic, seeing humans within its 5 m sensor range, time step 0.25 s, time limit
50 s, 500 test episodes.

Both keep the forecaster frame at 0.4 s (ETH/UCY's rate, the shipped forecasters' training rate):
history frames are sampled every 0.4 s by interpolating the 0.25 s simulation, and the forecast in
the observation is refreshed on the control step during which a new frame was recorded, so it is up
to one frame (0.4 s) old when read. Remaining differences from the anchors:

- Pedestrians are pymunk bodies driven by RVO2 velocities (bodies can push; contacts resolved by
  the physics) where the anchors move them kinematically by the ORCA velocity.
- CrowdNav++ draws the robot's start and goal uniformly in the square of half-width 6 sqrt(2) m,
  at least 6 m apart (``crowd_sim/envs/crowd_sim.py``, commit 9a860be); here the robot crosses
  the circle, (0, -r) to (0, r) (17 m at r = 6 sqrt(2)), through the centre where the 20 humans
  converge: a harder test than the anchor's. The 12 m x 12 m arena bounds nothing here (no walls
  in either).
- CrowdNav's and CrowdNav++'s ORCA-as-robot baselines are their own implementations (RVO2 with
  the robot among the visible humans); ours (planner ``orca``) follows the same recipe on pyrvo
  with CrowdNav's constants (safety space 0).
- CrowdNav++ predicts 5 steps of 0.25 s (1.25 s) with its GST network; the forecasters here give
  12 frames of 0.4 s (4.8 s).
- The 5 m sensor range hides humans by centre distance; CrowdNav++ keeps invisible humans' last
  observed states (extrapolated); here they are simply absent from the observation.
- The intrusion ratio follows CrowdNav++'s test (``rl/evaluation.py``, commit 3907731): the share
  of steps at which the robot's position lies within robot radius + human radius of a human's
  true position during the next 1.25 s. CrowdNav++ takes that future from its own look-ahead of
  the humans and does not count the episode's last step; here it is the positions the humans
  actually took, and the last steps are scored on the future the episode has.
- Success is the robot's centre within 0.3 m of the goal (CrowdNav: within the robot radius,
  0.3 m); the episode seeds are ours (:data:`TEST_SEEDS`), not the anchors' case numbering.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

#: id -> (entry point, default kwargs). Ids are added by ``crowdnav_geo.envs`` as environments land.
ENV_SPECS: dict[str, tuple[str, dict[str, Any]]] = {
    "CrowdGeo-v0": ("crowdnav_geo.envs.crowd_env:CrowdGeoEnv", {"preset": "circle_crossing"}),
    "CrowdGeo-Corridor-v0": ("crowdnav_geo.envs.crowd_env:CrowdGeoEnv", {"preset": "corridor"}),
    "CrowdGeo-Doorway-v0": ("crowdnav_geo.envs.crowd_env:CrowdGeoEnv", {"preset": "doorway"}),
    "CrowdGeo-Replay-v0": ("crowdnav_geo.envs.crowd_env:CrowdGeoEnv", {"preset": "replay"}),
    "CrowdGeo-CrowdNav-v0": ("crowdnav_geo.envs.crowd_env:CrowdGeoEnv", {"preset": "crowdnav"}),
    "CrowdGeo-CrowdNavPP-v0": (
        "crowdnav_geo.envs.crowd_env:CrowdGeoEnv",
        {"preset": "crowdnav_pp"},
    ),
}

#: The fixed test set of each protocol id: episode seeds ``first, first + 1, ...`` (500 episodes,
#: the anchors' ``test_size``). Training and tuning use seeds below 10000.
TEST_SEEDS: dict[str, tuple[int, int]] = {
    "CrowdGeo-CrowdNav-v0": (10_000, 500),
    "CrowdGeo-CrowdNavPP-v0": (10_000, 500),
}


def register_envs() -> None:
    """Register every id in :data:`ENV_SPECS` with Gymnasium, skipping ids already registered."""
    for env_id, (entry_point, kwargs) in ENV_SPECS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs))
