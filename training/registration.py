"""The missions as Gymnasium environments, registered under ``modpilot/``: one id per mission.

Importing ``modpilot.training`` registers them, so others' scripts make them the usual way::

    import gymnasium as gym
    import modpilot.training  # noqa: F401  (registers modpilot/*)

    env = gym.make("modpilot/TrackHold-v0", aircraft="uav_type1", scenario="track-any",
                   flight_mode="stabilised")
    envs = gym.make_vec("modpilot/TrackHold-v0", num_envs=4, vectorization_mode="async",
                        aircraft="uav_type1", flight_mode="stabilised")

(or ``gym.make("modpilot.training:modpilot/TrackHold-v0", ...)``, which imports it itself). Every
keyword of :class:`~training.env.MissionEnv` passes through (``reward``, ``sensor``,
``noise_scale``, ...); the episode's own timeout is the mission's (``timeout_steps``: truncated),
so no ``TimeLimit`` is added. SB3, RL Baselines3 Zoo and CleanRL-style scripts train on them
unchanged (tests/training/test_registration.py trains SB3's PPO through ``gym.make``).

``mission_env(mission, **kwargs)`` is the entry point, and what ``training.vector`` builds its
workers' envs with.
"""
from __future__ import annotations

import gymnasium as gym

from modpilot.mavlink_defs.flight_modes import DEFAULT_FLIGHT_MODE

NAMESPACE = "modpilot"
VERSION = 0
# env name -> mission (companion/missions/<mission>.toml)
MISSION_IDS = {"Approach": "approach", "Track": "track", "ApproachHold": "approach-hold",
               "TrackHold": "track-hold", "TrackHandover": "track-handover"}


def env_id(name: str) -> str:
    return f"{NAMESPACE}/{name}-v{VERSION}"


def mission_env(mission: str = "track-hold", aircraft: str = "uav_type1", scenario: str | None = None,
                flight_mode: str = DEFAULT_FLIGHT_MODE, **kwargs):
    """One mission's :class:`~training.env.MissionEnv` (``scenario``: a family other than the mission's own)."""
    from .env import MissionEnv

    return MissionEnv(aircraft, [mission], scenario=scenario, flight_mode=flight_mode, **kwargs)


def register_envs() -> list[str]:
    """Register every mission's id (again is a no-op); returns the ids."""
    ids = []
    for name, mission in MISSION_IDS.items():
        key = env_id(name)
        if key not in gym.registry:
            gym.register(id=key, entry_point=f"{__name__}:mission_env", kwargs={"mission": mission},
                         disable_env_checker=False, order_enforce=True)
        ids.append(key)
    return ids


__all__ = ["MISSION_IDS", "env_id", "mission_env", "register_envs"]
