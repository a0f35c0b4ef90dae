"""What flies on board: geometry, observation, missions, modules, policy, link, status.

The companion never imports ``sitl`` or ``training``: it learns the world only through
MAVLink, and the training env uses these same modules to build its observations.
"""
from .geometry import Geometry, Kinematics, ned_offset_m, relative_geometry, wrap_pi

__all__ = ["Geometry", "Kinematics", "ned_offset_m", "relative_geometry", "wrap_pi"]
