"""Gymnasium registration of every crowdnav-geo environment id.

Each id is registered once, at ``import crowdnav_geo``; a second call is a no-op. The entry points
are strings, so registering imports neither torch nor pymunk.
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
}


def register_envs() -> None:
    """Register every id in :data:`ENV_SPECS` with Gymnasium, skipping ids already registered."""
    for env_id, (entry_point, kwargs) in ENV_SPECS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs))
