"""Offline learning against the SITL's physics (env, rewards, curriculum, train, evaluate).

Importing it registers the missions with Gymnasium (``modpilot/TrackHold-v0``, ...:
``training.registration``)."""
from .registration import register_envs

register_envs()

__all__ = ["register_envs"]
