"""The telemetry both sides read, in one place: SI <-> MAVLink units, encode and decode side by side.

The SITL encodes (``sitl.telemetry``); the companion (``companion.link``), the monitor
(``modpilot.monitor``) and flight records (``modpilot.records``) decode. The SI side uses the
field names of ``sitl.state.AircraftState`` (and of the companion's ``Track``), so an encoded
state decodes to the same names. MAVLink units are those of common.xml:

====================  =================  ===================  ==========================
message               field              MAVLink unit         SI side
====================  =================  ===================  ==========================
GLOBAL_POSITION_INT   time_boot_ms       ms (vehicle time)    time_boot_ms
                      lat, lon           1e-7 deg             lat_deg, lon_deg
                      alt                mm above MSL         alt_m
                      relative_alt       mm above home        relative_alt_m
                      vx, vy, vz         cm/s (NED)           vn_mps, ve_mps, vd_mps
                      hdg                cdeg 0..35999        heading_deg (NaN: 65535)
ATTITUDE              roll, pitch, yaw   rad, yaw -pi..pi     phi_rad, theta_rad, psi_rad (0..2 pi)
                      roll/pitch/yawspeed rad/s               p_rps, q_rps, r_rps
HOME_POSITION         latitude, longitude 1e-7 deg            lat_deg, lon_deg
                      altitude           mm above MSL         alt_m
====================  =================  ===================  ==========================

Time stamps are sim time since the vehicle started; values are rounded to the nearest unit,
not floored (64.6 s is 64600 ms, not 64599).
"""
from __future__ import annotations

import math
from typing import NamedTuple

UINT16_MAX = 65535  # GLOBAL_POSITION_INT.hdg: heading unknown
TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------- units, SI -> MAVLink
def ms(t_s: float) -> int:
    return int(round(t_s * 1000))


def us(t_s: float) -> int:
    return int(round(t_s * 1e6))


def deg7(deg: float) -> int:
    return int(round(deg * 1e7))


def mm(m: float) -> int:
    return int(round(m * 1000))


def cm(m: float) -> int:
    return int(round(m * 100))


def cdeg(rad: float) -> int:
    """A heading in centidegrees 0..35999."""
    return int(round(math.degrees(rad) * 100.0)) % 36000


def wrap_pi(rad: float) -> float:
    return (rad + math.pi) % TWO_PI - math.pi


# ---------------------------------------------------------------- GLOBAL_POSITION_INT
class Position(NamedTuple):
    time_boot_ms: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    relative_alt_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    heading_deg: float  # NaN when the sender did not know it (hdg 65535)


def encode_global_position_int(dialect, t_s: float, s, home_alt_m: float):
    """GLOBAL_POSITION_INT of state ``s`` (lat_deg, lon_deg, alt_m, vn/ve/vd_mps, psi_rad) at sim time ``t_s``."""
    return dialect.MAVLink_global_position_int_message(
        ms(t_s), deg7(s.lat_deg), deg7(s.lon_deg), mm(s.alt_m), mm(s.alt_m - home_alt_m),
        cm(s.vn_mps), cm(s.ve_mps), cm(s.vd_mps), cdeg(s.psi_rad))


def decode_global_position_int(msg) -> Position:
    return Position(msg.time_boot_ms, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0, msg.relative_alt / 1000.0,
                    msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0,
                    math.nan if msg.hdg == UINT16_MAX else msg.hdg / 100.0)


# ---------------------------------------------------------------- ATTITUDE
class Attitude(NamedTuple):
    time_boot_ms: int
    phi_rad: float  # roll, + right wing down
    theta_rad: float  # pitch, + nose up
    psi_rad: float  # heading, 0 north, + clockwise, in [0, 2 pi)
    p_rps: float
    q_rps: float
    r_rps: float

    @property
    def roll_deg(self) -> float:
        return math.degrees(self.phi_rad)

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.theta_rad)

    @property
    def heading_deg(self) -> float:
        return math.degrees(self.psi_rad)


def encode_attitude(dialect, t_s: float, s):
    """ATTITUDE of state ``s`` (phi/theta/psi_rad, p/q/r_rps) at sim time ``t_s``; yaw sent in -pi..pi."""
    return dialect.MAVLink_attitude_message(ms(t_s), s.phi_rad, s.theta_rad, wrap_pi(s.psi_rad),
                                            s.p_rps, s.q_rps, s.r_rps)


def decode_attitude(msg) -> Attitude:
    return Attitude(msg.time_boot_ms, msg.roll, msg.pitch, msg.yaw % TWO_PI,
                    msg.rollspeed, msg.pitchspeed, msg.yawspeed)


# ---------------------------------------------------------------- HOME_POSITION
class Home(NamedTuple):
    lat_deg: float
    lon_deg: float
    alt_m: float


def encode_home_position(dialect, t_s: float, home):
    """HOME_POSITION at ``home`` (lat_deg, lon_deg, alt_m); local frame at home, no approach."""
    return dialect.MAVLink_home_position_message(
        deg7(home.lat_deg), deg7(home.lon_deg), mm(home.alt_m), 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, us(t_s))


def decode_home_position(msg) -> Home:
    return Home(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
