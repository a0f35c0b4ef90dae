"""The typed state snapshot of one aircraft, in SI units (the world's one state type), and the
inner loops' per-frame sample of it.

Both the JSBSim own-ship (``sitl.fdm``) and the kinematic target (``sitl.target``)
report their state as an :class:`AircraftState`. Angles are radians, distances metres,
speeds metres per second; altitude is above mean sea level (the terrain is at 0 m).
The fields are those MAVLink telemetry can carry (GLOBAL_POSITION_INT, ATTITUDE,
LOCAL_POSITION_NED), so the companion can rebuild the same values from the wire.
"""
from __future__ import annotations

from typing import NamedTuple

FT_TO_M = 0.3048
M_TO_FT = 1.0 / FT_TO_M


class AircraftState(NamedTuple):
    """One aircraft at one instant of sim time (immutable; a NamedTuple, cheap to build
    twice per control step)."""

    time_s: float
    lat_deg: float  # geodetic latitude
    lon_deg: float  # longitude
    alt_m: float  # above mean sea level
    vn_mps: float  # velocity north (NED)
    ve_mps: float  # velocity east
    vd_mps: float  # velocity down
    u_mps: float  # body-axis velocity, forward
    v_mps: float  # body-axis velocity, right
    w_mps: float  # body-axis velocity, down
    phi_rad: float  # roll, + right wing down
    theta_rad: float  # pitch, + nose up
    psi_rad: float  # true heading (yaw), 0 north, + clockwise, in [0, 2*pi)
    p_rps: float  # body roll rate
    q_rps: float  # body pitch rate
    r_rps: float  # body yaw rate
    tas_mps: float  # true airspeed
    alpha_rad: float = 0.0  # angle of attack
    beta_rad: float = 0.0  # sideslip

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return cls._fields


class LoopSample(NamedTuple):
    """What the stabilised mode's inner loops read at every JSBSim frame (``FlightDynamics.loop_sample``):
    the own-ship's attitude, rates and air data, SI units."""

    phi_rad: float  # roll, + right wing down
    theta_rad: float  # pitch, + nose up
    p_rps: float  # body roll rate
    q_rps: float  # body pitch rate
    r_rps: float  # body yaw rate
    beta_rad: float  # sideslip to the air, + wind from the right (nose left of the wind)
    tas_mps: float  # true airspeed
    qbar_pa: float  # dynamic pressure
