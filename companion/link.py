"""The companion's MAVLink link to the vehicle: telemetry in, HEARTBEAT and MANUAL_CONTROL out.

Listens on the SITL's companion stream (udp 127.0.0.1:14540 for instance 0, ``ports(N)``) and answers
the address the telemetry comes from. It keeps the latest picture of the own-ship
(sysid 1) and the target (sysid 2, the SITL's kinematic target) from GLOBAL_POSITION_INT
and ATTITUDE, plus HOME_POSITION, and knows how old each part is. The companion identifies
as sysid 1 compid 191 (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID).
"""
from __future__ import annotations

import math
import select
import socket
import time
from dataclasses import dataclass, field

from mavlink_defs.framing import pack
from mavlink_defs.identity import ports
from mavlink_defs.manual_control import StickCommand, stick_to_manual_control

OWN_SYSID, TARGET_SYSID = 1, 2
COMPANION_COMPID = 191
SIGNING_EPOCH_S = 1_420_070_400


@dataclass
class Track:
    """The latest telemetry of one aircraft, in SI units (the fields ``companion.observation`` reads)."""

    lat_deg: float = math.nan
    lon_deg: float = math.nan
    alt_m: float = math.nan
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    vd_mps: float = 0.0
    phi_rad: float = 0.0
    theta_rad: float = 0.0
    psi_rad: float = 0.0
    p_rps: float = 0.0
    q_rps: float = 0.0
    r_rps: float = 0.0
    position_ms: int = -1  # time_boot_ms of the last GLOBAL_POSITION_INT (vehicle time)
    attitude_ms: int = -1  # time_boot_ms of the last ATTITUDE
    position_wall: float = -math.inf  # when they arrived (time.monotonic)
    attitude_wall: float = -math.inf
    heartbeat_wall: float = -math.inf

    @property
    def complete(self) -> bool:
        return self.position_ms >= 0 and self.attitude_ms >= 0

    def age_s(self, now: float) -> float:
        return now - min(self.position_wall, self.attitude_wall)


@dataclass
class LinkCounters:
    received: int = 0
    bad: int = 0
    sent: int = 0
    manual_control: int = 0
    by_type: dict = field(default_factory=dict)


class VehicleLink:
    def __init__(self, dialect, instance: int = 0, port: int | None = None, host: str = "127.0.0.1",
                 signing_key: bytes | None = None):
        self.d = dialect
        self.port = port if port is not None else ports(instance).companion
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, self.port))
        self.sock.setblocking(False)
        self.decoder = dialect.MAVLink(None)
        self.decoder.robust_parsing = True
        self.encoder = dialect.MAVLink(None, srcSystem=OWN_SYSID, srcComponent=COMPANION_COMPID)
        if signing_key is not None:
            self.encoder.signing.secret_key = signing_key
            self.encoder.signing.sign_outgoing = True
            self.encoder.signing.timestamp = int((time.time() - SIGNING_EPOCH_S) * 1e5)
        self.vehicle_addr: tuple[str, int] | None = None
        self.own, self.target = Track(), Track()
        self.home: tuple[float, float, float] | None = None
        self.counters = LinkCounters()
        self.last_receive_wall = -math.inf

    # ------------------------------------------------------------------ input
    def fileno(self) -> int:
        return self.sock.fileno()

    def poll(self, timeout_s: float = 0.0, until=None) -> list:
        """Read what arrived (waiting up to ``timeout_s`` for the first datagram); update the picture.

        ``until()`` true stops the draining early (the picture a decision waits for is complete:
        decide now, read the rest after).
        """
        if timeout_s > 0:
            select.select([self.sock], [], [], timeout_s)
        out = []
        while until is None or not until():
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.counters.bad += 1
                continue
            self.vehicle_addr = addr
            self.last_receive_wall = time.monotonic()
            for msg in self.decoder.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":
                    self.counters.bad += 1
                    continue
                self.counters.received += 1
                self._update(msg)
                out.append(msg)
        return out

    def _update(self, msg) -> None:
        kind, sysid, now = msg.get_type(), msg.get_srcSystem(), time.monotonic()
        track = self.own if sysid == OWN_SYSID else self.target if sysid == TARGET_SYSID else None
        if kind == "HOME_POSITION" and sysid == OWN_SYSID:
            self.home = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        if track is None:
            return
        if kind == "HEARTBEAT":
            track.heartbeat_wall = now
        elif kind == "GLOBAL_POSITION_INT":  # 1e-7 deg, mm, cm/s
            track.lat_deg, track.lon_deg, track.alt_m = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
            track.vn_mps, track.ve_mps, track.vd_mps = msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01
            track.position_ms, track.position_wall = msg.time_boot_ms, now
        elif kind == "ATTITUDE":  # rad, rad/s
            track.phi_rad, track.theta_rad = msg.roll, msg.pitch
            track.psi_rad = msg.yaw % (2 * math.pi)
            track.p_rps, track.q_rps, track.r_rps = msg.rollspeed, msg.pitchspeed, msg.yawspeed
            track.attitude_ms, track.attitude_wall = msg.time_boot_ms, now

    def ready(self) -> bool:
        """Both heartbeats seen and both aircraft's position and attitude known."""
        return (self.own.heartbeat_wall > -math.inf and self.target.heartbeat_wall > -math.inf
                and self.own.complete and self.target.complete)

    def wait_ready(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not self.ready():
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(
                    f"no vehicle on udp port {self.port} within {timeout_s:g} s: expected HEARTBEATs from "
                    f"sysid {OWN_SYSID} (own-ship) and {TARGET_SYSID} (target) and their telemetry")
            self.poll(min(0.2, left))

    # ------------------------------------------------------------------ output
    def _send(self, msg) -> None:
        if self.vehicle_addr is None:
            return
        self.sock.sendto(pack(msg, self.encoder), self.vehicle_addr)
        self.counters.sent += 1

    def request_streams(self, off: tuple[str, ...] = ("GPS_RAW_INT", "VFR_HUD", "LOCAL_POSITION_NED",
                                                       "ADSB_VEHICLE", "SYS_STATUS", "SYSTEM_TIME")) -> None:
        """Turn off, on our link only, the own-ship streams the companion does not use."""
        d = self.d
        for name in off:
            self._send(d.MAVLink_command_long_message(OWN_SYSID, 1, d.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                      getattr(d, f"MAVLINK_MSG_ID_{name}"), -1, 0, 0, 0, 0, 0))

    def send_heartbeat(self, system_status: int) -> None:
        d = self.d
        self._send(d.MAVLink_heartbeat_message(d.MAV_TYPE_ONBOARD_CONTROLLER, d.MAV_AUTOPILOT_INVALID, 0, 0,
                                               system_status, 3))

    def send_manual_control(self, stick: StickCommand) -> None:
        x, y, z, r = stick_to_manual_control(stick)  # the one tested mapping
        self._send(self.d.MAVLink_manual_control_message(OWN_SYSID, x, y, z, r, 0))
        self.counters.manual_control += 1

    def send_statustext(self, severity: int, text: str) -> None:
        self._send(self.d.MAVLink_statustext_message(severity, text.encode()[:50]))

    def send_module_status(self, time_ms: int, distance_m: float, aa_deg: float, hca_deg: float, handovers: int,
                           steps: int, active: int, phase: int, termination: int, name: str) -> None:
        self._send(self.d.MAVLink_modpilot_module_status_message(
            int(time_ms) * 1000, distance_m, aa_deg, hca_deg, handovers, min(steps, 65535), active, phase,
            termination, name.encode()[:16]))

    def close(self) -> None:
        self.sock.close()
