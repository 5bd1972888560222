"""crowdnav-geo: robot navigation through human crowds.

A pymunk crowd simulator (``crowdnav_geo.sim``, ``crowdnav_geo.crowd``), the ETH/UCY data layer
(``crowdnav_geo.data``), a geometric GNN trajectory forecaster (``crowdnav_geo.forecast``) and
Gymnasium / PettingZoo environments (``crowdnav_geo.envs``).

Importing this package registers the environments with Gymnasium and nothing heavier: torch and
pygame are imported only by the modules that need them.
"""

from crowdnav_geo._version import __version__
from crowdnav_geo.registration import register_envs

register_envs()

__all__ = ["__version__", "register_envs"]
