"""MAVLink telemetry messages built from the world's state: SI -> MAVLink units, once.

The messages the other side decodes (GLOBAL_POSITION_INT, ATTITUDE, HOME_POSITION) are encoded
by ``mavlink_defs.telemetry``, beside their decoders; the rest here, with its unit helpers.
MAVLink units (common.xml): positions in 1e-7 degrees, altitudes in mm, velocities in cm/s,
headings in centidegrees 0..35999, attitude in radians (-pi..pi). Every time stamp
(``time_boot_ms``, ``time_usec``) is sim time since the vehicle started.
"""
from __future__ import annotations

import math

from modpilot.mavlink_defs.telemetry import (UINT16_MAX, cdeg, deg7, encode_attitude, encode_global_position_int,
                                             encode_home_position, mm, ms, us)
from modpilot.mavlink_defs.modes import CustomMode

from .state import AircraftState
from .target import radii_of_curvature_m

ICAO_TARGET = 0xA0_00_02  # the target's (made-up) ICAO address, shown by ground stations


def local_ned_m(home_lat_deg: float, home_lon_deg: float, home_alt_m: float,
                s: AircraftState) -> tuple[float, float, float]:
    """Position relative to home in the local tangent frame (north, east, down), metres."""
    r_north, r_east = radii_of_curvature_m(math.radians(home_lat_deg), home_alt_m)
    return (math.radians(s.lat_deg - home_lat_deg) * r_north,
            math.radians(s.lon_deg - home_lon_deg) * r_east,
            home_alt_m - s.alt_m)


class TelemetryBuilder:
    """Builds each stream's message for one vehicle; ``dialect`` is passed in, never global."""

    def __init__(self, dialect, home: AircraftState, epoch_unix_s: float):
        self.d = dialect
        self.home = home
        self.epoch_unix_s = epoch_unix_s

    # ------------------------------------------------------------------ own-ship and target
    def heartbeat(self, system_status: int, custom_mode: int) -> object:
        d = self.d
        base = (d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | d.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
                | d.MAV_MODE_FLAG_SAFETY_ARMED)
        if custom_mode == CustomMode.STABILISED:  # base_mode says it too, for a ground station without our table
            base |= d.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif custom_mode == CustomMode.AUTO:  # an onboard plan: the own-ship's mission, the target's script
            base |= d.MAV_MODE_FLAG_STABILIZE_ENABLED | d.MAV_MODE_FLAG_GUIDED_ENABLED | d.MAV_MODE_FLAG_AUTO_ENABLED
        return d.MAVLink_heartbeat_message(d.MAV_TYPE_FIXED_WING, d.MAV_AUTOPILOT_GENERIC, base,
                                           custom_mode, system_status, 3)

    def global_position_int(self, t_s: float, s: AircraftState) -> object:
        return encode_global_position_int(self.d, t_s, s, self.home.alt_m)

    def attitude(self, t_s: float, s: AircraftState) -> object:
        return encode_attitude(self.d, t_s, s)

    def gps_raw_int(self, t_s: float, s: AircraftState) -> object:
        ground_speed = math.hypot(s.vn_mps, s.ve_mps)
        cog = cdeg(math.atan2(s.ve_mps, s.vn_mps)) if ground_speed > 0.1 else cdeg(s.psi_rad)
        return self.d.MAVLink_gps_raw_int_message(
            us(t_s), self.d.GPS_FIX_TYPE_3D_FIX, deg7(s.lat_deg), deg7(s.lon_deg),
            mm(s.alt_m), 80, 120, int(round(ground_speed * 100)), cog, 14)

    def local_position_ned(self, t_s: float, s: AircraftState) -> object:
        n, e, dn = local_ned_m(self.home.lat_deg, self.home.lon_deg, self.home.alt_m, s)
        return self.d.MAVLink_local_position_ned_message(ms(t_s), n, e, dn, s.vn_mps, s.ve_mps, s.vd_mps)

    def vfr_hud(self, s: AircraftState, throttle_norm: float) -> object:
        # airspeed: true airspeed (the sim has no pitot model), m/s
        return self.d.MAVLink_vfr_hud_message(
            s.tas_mps, math.hypot(s.vn_mps, s.ve_mps), int(math.degrees(s.psi_rad)) % 360,
            int(round(throttle_norm * 100)), s.alt_m, -s.vd_mps)

    def sys_status(self, load_permille: int, drop_rate_cpermille: int, errors_comm: int) -> object:
        d = self.d
        sensors = (d.MAV_SYS_STATUS_SENSOR_3D_GYRO | d.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | d.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | d.MAV_SYS_STATUS_SENSOR_GPS
                   | d.MAV_SYS_STATUS_SENSOR_RC_RECEIVER)
        # No geofence (present and enabled clear), and none breached: the health bit set, as ArduPilot
        # sends it. Ground stations read a clear MAV_SYS_STATUS_GEOFENCE health bit as a breach whatever
        # "present" says (MAVProxy's fence module: "fence breach").
        health = sensors | d.MAV_SYS_STATUS_GEOFENCE
        return d.MAVLink_sys_status_message(sensors, sensors, health, load_permille, UINT16_MAX, -1, -1,
                                            drop_rate_cpermille, errors_comm, 0, 0, 0, 0)

    def system_time(self, t_s: float) -> object:
        return self.d.MAVLink_system_time_message(int(round((self.epoch_unix_s + t_s) * 1e6)), ms(t_s))

    def home_position(self, t_s: float) -> object:
        return encode_home_position(self.d, t_s, self.home)

    def adsb_vehicle(self, s: AircraftState, report_age_s: float = 0.0) -> object:
        """ADSB_VEHICLE of the target; ``tslc``: whole seconds since the report was true (0..255)."""
        d = self.d
        flags = (d.ADSB_FLAGS_VALID_COORDS | d.ADSB_FLAGS_VALID_ALTITUDE | d.ADSB_FLAGS_VALID_HEADING
                 | d.ADSB_FLAGS_VALID_VELOCITY | d.ADSB_FLAGS_VALID_CALLSIGN)
        return d.MAVLink_adsb_vehicle_message(
            ICAO_TARGET, deg7(s.lat_deg), deg7(s.lon_deg), d.ADSB_ALTITUDE_TYPE_GEOMETRIC,
            mm(s.alt_m), cdeg(s.psi_rad), int(round(math.hypot(s.vn_mps, s.ve_mps) * 100)),
            int(round(-s.vd_mps * 100)), b"TARGET", d.ADSB_EMITTER_TYPE_UAV, min(255, max(0, int(report_age_s + 1e-6))), flags, 0)

    # ------------------------------------------------------------------ replies
    def autopilot_version(self, version: tuple[int, int, int]) -> object:
        d = self.d
        caps = (d.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | d.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | d.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | d.MAV_PROTOCOL_CAPABILITY_MISSION_INT)
        sw = (version[0] << 24) | (version[1] << 16) | (version[2] << 8) | 0xFF  # FIRMWARE_VERSION_TYPE_OFFICIAL
        return d.MAVLink_autopilot_version_message(caps, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1)

    def statustext(self, severity: int, text: str) -> object:
        return self.d.MAVLink_statustext_message(severity, text.encode()[:50])

    def command_ack(self, command: int, result: int, target_system: int, target_component: int) -> object:
        return self.d.MAVLink_command_ack_message(command, result, 0, 0, target_system, target_component)

    def param_value(self, name: str, value: float, kind: int, count: int, index: int) -> object:
        return self.d.MAVLink_param_value_message(name.encode(), value, kind, count, index)

    def timesync(self, tc1_ns: int, ts1: int) -> object:
        return self.d.MAVLink_timesync_message(tc1_ns, ts1)
