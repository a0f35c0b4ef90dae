"""Relative geometry between the UAV and its target: the paper's S_relative (Table 2).

Pure functions of positions (geodetic latitude/longitude in degrees, altitude in metres
above MSL), headings and the target's velocity, so that the training env (from
``sitl.world`` state) and the companion (from MAVLink telemetry) compute them alike.

Conventions (the paper's Section 4.1.2 and Figure 8):

* ``dx_m``, ``dy_m``, ``dz_m``: UAV -> target offset, north, east and *up* (target above
  the UAV = positive ``dz_m``), in the UAV's local tangent plane.
* ``pitch_to_target_rad`` (p^t): elevation of the line of sight, + target above.
* ``heading_to_target_rad`` (h^t): true bearing of the line of sight, in [0, 2*pi).
* ``distance_m`` (D): 3-D Euclidean distance.
* ``aspect_angle_rad`` (AA): angle at the target between its tail (minus its velocity
  vector) and the line target -> UAV: 0 directly behind, pi directly in front.
* ``heading_cross_angle_rad`` (HCA): |heading difference|, 0 same direction, pi opposite.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Protocol

WGS84_A_M = 6_378_137.0
WGS84_E2 = 6.69437999014e-3
TWO_PI = 2.0 * math.pi


class Kinematics(Protocol):
    """What geometry needs of an aircraft (``sitl.AircraftState`` has these fields)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    psi_rad: float
    vn_mps: float
    ve_mps: float
    vd_mps: float


class Geometry(NamedTuple):
    dx_m: float
    dy_m: float
    dz_m: float
    pitch_to_target_rad: float
    heading_to_target_rad: float
    distance_m: float
    aspect_angle_rad: float
    heading_cross_angle_rad: float


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` wrapped into [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


def _frame(lat_deg: float, lon_deg: float) -> tuple[float, float, float, float]:
    """sin / cos of latitude and longitude: what the ECEF position and the NED frame of a point both need
    (computed once per point and step: relative_geometry runs at every env step)."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    return math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)


def _ecef_in(frame: tuple[float, float, float, float], alt_m: float) -> tuple[float, float, float]:
    """A point's ECEF position (WGS-84, m) from its _frame and altitude."""
    s, c, so, co = frame
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    return (n + alt_m) * c * co, (n + alt_m) * c * so, (n * (1.0 - WGS84_E2) + alt_m) * s


def _ned_in(frame: tuple[float, float, float, float], dx: float, dy: float, dz: float) -> tuple[float, float, float]:
    """An ECEF vector expressed in the north-east-down frame of a point's _frame."""
    sl, cl, so, co = frame
    return (-sl * co * dx - sl * so * dy + cl * dz, -so * dx + co * dy, -cl * co * dx - cl * so * dy - sl * dz)


def _ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    return _ecef_in(_frame(lat_deg, lon_deg), alt_m)


def _to_ned(lat_deg: float, lon_deg: float, dx: float, dy: float, dz: float) -> tuple[float, float, float]:
    """An ECEF vector expressed in the north-east-down frame at (lat, lon)."""
    return _ned_in(_frame(lat_deg, lon_deg), dx, dy, dz)


def ned_offset_m(lat0_deg: float, lon0_deg: float, alt0_m: float,
                 lat1_deg: float, lon1_deg: float, alt1_m: float) -> tuple[float, float, float]:
    """Point 1 relative to point 0 in point 0's local north-east-down frame (exact, via ECEF)."""
    frame0 = _frame(lat0_deg, lon0_deg)
    x0, y0, z0 = _ecef_in(frame0, alt0_m)
    x1, y1, z1 = _ecef(lat1_deg, lon1_deg, alt1_m)
    return _ned_in(frame0, x1 - x0, y1 - y0, z1 - z0)


def relative_geometry(own: Kinematics, target: Kinematics) -> Geometry:
    """The paper's S_relative between ``own`` (the UAV) and ``target``."""
    own_frame, target_frame = _frame(own.lat_deg, own.lon_deg), _frame(target.lat_deg, target.lon_deg)
    x0, y0, z0 = _ecef_in(own_frame, own.alt_m)
    x1, y1, z1 = _ecef_in(target_frame, target.alt_m)
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    north, east, down = _ned_in(own_frame, dx, dy, dz)  # the UAV's frame
    up = -down
    horizontal = math.hypot(north, east)
    distance = math.sqrt(horizontal * horizontal + up * up)
    # AA, in the target's own local frame (its velocity is given there): the angle between
    # its tail (minus its velocity) and the UAV seen from the target (minus the LOS).
    t_north, t_east, t_down = _ned_in(target_frame, dx, dy, dz)
    vn, ve, vd = target.vn_mps, target.ve_mps, target.vd_mps
    speed = math.sqrt(vn * vn + ve * ve + vd * vd)
    if speed < 1e-6:  # a target at rest: its heading stands for its velocity
        vn, ve, vd, speed = math.cos(target.psi_rad), math.sin(target.psi_rad), 0.0, 1.0
    if distance > 0.0:
        cos_aa = (vn * t_north + ve * t_east + vd * t_down) / (speed * distance)
        aspect = math.acos(max(-1.0, min(1.0, cos_aa)))
    else:
        aspect = 0.0
    return Geometry(
        dx_m=north,
        dy_m=east,
        dz_m=up,
        pitch_to_target_rad=math.atan2(up, horizontal),
        heading_to_target_rad=math.atan2(east, north) % TWO_PI,
        distance_m=distance,
        aspect_angle_rad=aspect,
        heading_cross_angle_rad=abs(wrap_pi(own.psi_rad - target.psi_rad)),
    )
