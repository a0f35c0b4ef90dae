"""The companion's MAVLink link to the vehicle: telemetry in, HEARTBEAT and MANUAL_CONTROL out.

Listens on the SITL's companion stream (udp 127.0.0.1:14540 for instance 0, ``ports(N)``) and
talks to one vehicle: the source address of the first HEARTBEAT from the own-ship autopilot
(``identity.OWN_SYSID`` / ``AUTOPILOT_COMPID``). From then on only that address is heard:
datagrams from any other socket (junk, a spoofer, a second SITL) are counted and dropped, so
they can neither feed the picture nor redirect our MANUAL_CONTROL. The socket is
``mavlink_defs.udp.UdpEndpoint``, as the SITL's are: each datagram is parsed on its own (a
truncated or corrupted frame is one bad datagram and cannot swallow the next one), at most
``MAX_DATAGRAMS_PER_POLL`` per poll.

It keeps the latest picture of the own-ship and the target (``TARGET_SYSID``, the SITL's
kinematic target) from GLOBAL_POSITION_INT and ATTITUDE, plus HOME_POSITION (decoded into SI by
``mavlink_defs.telemetry``, where the SITL encodes them), and knows how
old each part is; ``read_param`` asks the vehicle one parameter (PARAM_REQUEST_READ ->
PARAM_VALUE); ``set_mode`` asks it for a flight mode (MAV_CMD_DO_SET_MODE -> COMMAND_ACK), and
``vehicle_mode`` is the custom_mode its HEARTBEAT shows. The companion identifies as
``OWN_SYSID`` / ``COMPANION_COMPID`` (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID).
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import (AUTOPILOT_COMPID, BROADCAST, COMPANION_COMPID, OWN_SYSID,
                                            TARGET_COMPID, TARGET_SYSID, ports)
from modpilot.mavlink_defs.manual_control import StickCommand, stick_to_manual_control
from modpilot.mavlink_defs.modes import NO_CUSTOM_MODE, set_mode_params
from modpilot.mavlink_defs.signing import sign_outgoing
from modpilot.mavlink_defs.telemetry import decode_attitude, decode_global_position_int, decode_home_position
from modpilot.mavlink_defs.udp import LOOPBACK, UdpEndpoint

PARAM_RETRY_S = 0.5  # PARAM_REQUEST_READ is sent again this often until PARAM_VALUE comes
COMMAND_RETRY_S = 0.5  # a COMMAND_LONG is sent again this often (confirmation + 1) until its COMMAND_ACK comes


# what the vehicle answers a plan's upload or download with (companion.plan_client reads them)
MISSION_ANSWERS = frozenset({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_COUNT",
                             "MISSION_ITEM_INT"})


class NoVehicle(TimeoutError):
    """No vehicle (or not all of its telemetry, or no answer to a request) within the time allowed."""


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
    datagrams: int = 0  # every datagram read, from anyone
    received: int = 0  # valid messages from the vehicle
    bad: int = 0  # datagrams that held no valid frame (junk, a flipped bit, a truncated frame) or parts of them
    foreign: int = 0  # datagrams from another socket than the vehicle's (junk, spoofers, a second SITL)
    other_source: int = 0  # valid messages from the vehicle's address but not from its own-ship or target
    sent: int = 0
    manual_control: int = 0


class VehicleLink:
    def __init__(self, dialect, instance: int = 0, port: int | None = None, host: str = LOOPBACK,
                 signing_key: bytes | None = None):
        self.d = dialect
        self.host = host
        self.port = port if port is not None else ports(instance).companion
        # its parser counts the bad parts by reason; LinkCounters.bad sums them
        self.udp = UdpEndpoint(dialect, host, self.port, in_use="the companion listens there for its vehicle "
                               "(stop that process, or fly another --instance)")
        self.encoder = dialect.MAVLink(None, srcSystem=OWN_SYSID, srcComponent=COMPANION_COMPID)
        if signing_key is not None:
            sign_outgoing(self.encoder, signing_key)
        self.vehicle_addr: tuple[str, int] | None = None  # where the own-ship's first HEARTBEAT came from
        self.own, self.target = Track(), Track()
        self.home: tuple[float, float, float] | None = None
        self.params: dict[str, float] = {}  # PARAM_VALUEs heard from the own-ship autopilot
        self.acks: dict[int, int] = {}  # COMMAND_ACK to us: command -> MAV_RESULT (the latest)
        self.vehicle_mode: int | None = None  # the own-ship HEARTBEAT's custom_mode (mavlink_defs.modes.CustomMode)
        # the plan (companion.plan_client): MISSION_CURRENT's (seq, total, mission_state, mission_mode), the seqs
        # MISSION_ITEM_REACHED said, and the mission protocol's answers to us, oldest first
        self.mission_current: tuple[int, int, int, int] | None = None
        self.reached: list[int] = []
        self.mission_inbox: deque = deque(maxlen=256)
        self.counters = LinkCounters()
        self.last_receive_wall = -math.inf  # the last valid message from the vehicle (time.monotonic)

    # ------------------------------------------------------------------ input
    def fileno(self) -> int:
        return self.udp.fileno()

    def poll(self, timeout_s: float = 0.0, until=None) -> list:
        """Read what arrived (waiting up to ``timeout_s`` for the first datagram); update the picture.

        ``until()`` true stops the draining early (the picture a decision waits for is complete:
        decide now, read the rest after). At most ``MAX_DATAGRAMS_PER_POLL`` datagrams per call.
        """
        if timeout_s > 0 and not self.udp.wait(timeout_s):
            return []
        out = []
        for data, addr in self.udp.datagrams(until):
            self.counters.datagrams += 1
            if self.vehicle_addr is not None and addr != self.vehicle_addr:
                self.counters.foreign += 1
                continue
            for msg in self._parse(data):
                if self.vehicle_addr is None:
                    if msg.get_type() != "HEARTBEAT" or _source(msg) != (OWN_SYSID, AUTOPILOT_COMPID):
                        continue  # nothing counts before the own-ship autopilot has said who it is
                    self.vehicle_addr = addr
                self.counters.received += 1
                self.last_receive_wall = time.monotonic()
                self._update(msg)
                out.append(msg)
        return out

    def _parse(self, data: bytes) -> list:
        """The valid messages of one datagram (parsed on its own); its bad parts are counted."""
        good, bad = self.udp.parser.parse(data)
        self.counters.bad += bad
        return good

    def _update(self, msg) -> None:
        kind, source, now = msg.get_type(), _source(msg), time.monotonic()
        track = self.own if source == (OWN_SYSID, AUTOPILOT_COMPID) else \
            self.target if source == (TARGET_SYSID, TARGET_COMPID) else None
        if track is None:
            self.counters.other_source += 1
            return
        if kind == "HEARTBEAT":
            track.heartbeat_wall = now
            if track is self.own:
                self.vehicle_mode = msg.custom_mode
        elif kind == "GLOBAL_POSITION_INT":
            p = decode_global_position_int(msg)
            track.lat_deg, track.lon_deg, track.alt_m = p.lat_deg, p.lon_deg, p.alt_m
            track.vn_mps, track.ve_mps, track.vd_mps = p.vn_mps, p.ve_mps, p.vd_mps
            track.position_ms, track.position_wall = p.time_boot_ms, now
        elif kind == "ATTITUDE":
            a = decode_attitude(msg)
            track.phi_rad, track.theta_rad, track.psi_rad = a.phi_rad, a.theta_rad, a.psi_rad
            track.p_rps, track.q_rps, track.r_rps = a.p_rps, a.q_rps, a.r_rps
            track.attitude_ms, track.attitude_wall = a.time_boot_ms, now
        elif kind == "HOME_POSITION" and track is self.own:
            self.home = tuple(decode_home_position(msg))
        elif kind == "COMMAND_ACK" and track is self.own and (msg.target_system, msg.target_component) in (
                (OWN_SYSID, COMPANION_COMPID), (BROADCAST, BROADCAST)):  # ours, or from a sender that addresses none
            self.acks[msg.command] = msg.result
        elif kind == "MISSION_CURRENT" and track is self.own:
            self.mission_current = (msg.seq, msg.total, msg.mission_state, msg.mission_mode)
        elif kind == "MISSION_ITEM_REACHED" and track is self.own:
            self.reached.append(msg.seq)
        elif kind in MISSION_ANSWERS and track is self.own and (msg.target_system, msg.target_component) == (
                OWN_SYSID, COMPANION_COMPID):
            self.mission_inbox.append(msg)
        elif kind == "PARAM_VALUE" and track is self.own:  # param_id: char[16], NUL-padded
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
            self.params[name.rstrip("\x00")] = float(msg.param_value)

    def ready(self) -> bool:
        """Both heartbeats seen and both aircraft's position and attitude known."""
        return (self.own.heartbeat_wall > -math.inf and self.target.heartbeat_wall > -math.inf
                and self.own.complete and self.target.complete)

    def wait_vehicle(self, timeout_s: float) -> tuple[str, int]:
        """Wait for the own-ship autopilot's HEARTBEAT; from then on only its address is heard."""
        deadline = time.monotonic() + timeout_s
        while self.vehicle_addr is None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise NoVehicle(f"no vehicle on udp {self.host}:{self.port} within {timeout_s:g} s: expected a "
                                f"HEARTBEAT from sysid {OWN_SYSID} compid {AUTOPILOT_COMPID} (the own-ship autopilot)")
            self.poll(min(0.2, left))
        return self.vehicle_addr

    def wait_ready(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not self.ready():
            left = deadline - time.monotonic()
            if left <= 0:
                raise NoVehicle(
                    f"no vehicle on udp {self.host}:{self.port} within {timeout_s:g} s: expected HEARTBEATs from "
                    f"sysid {OWN_SYSID} (own-ship) and {TARGET_SYSID} (target) and their telemetry"
                    + (f" (heard only {self.vehicle_addr[0]}:{self.vehicle_addr[1]}'s "
                       f"{'own-ship' if self.own.complete else 'heartbeat'})" if self.vehicle_addr else ""))
            self.poll(min(0.2, left))

    def read_param(self, name: str, timeout_s: float) -> float:
        """The value of the vehicle's parameter ``name`` (PARAM_REQUEST_READ by name, param_index -1;
        the answer is a PARAM_VALUE with that param_id). Raises :class:`NoVehicle` without an answer."""
        if self.vehicle_addr is None:
            raise NoVehicle(f"parameter {name}: no vehicle yet (wait_vehicle first)")
        self.params.pop(name, None)
        deadline, next_request = time.monotonic() + timeout_s, 0.0
        while name not in self.params:
            now = time.monotonic()
            if now >= deadline:
                raise NoVehicle(f"the vehicle at udp {self.vehicle_addr[0]}:{self.vehicle_addr[1]} did not answer "
                                f"PARAM_REQUEST_READ {name} within {timeout_s:g} s (expected a PARAM_VALUE: is it "
                                "a modpilot SITL?)")
            if now >= next_request:
                self._send(self.d.MAVLink_param_request_read_message(OWN_SYSID, AUTOPILOT_COMPID, name.encode(), -1))
                next_request = now + PARAM_RETRY_S
            self.poll(min(0.05, max(0.0, deadline - now)))
        return self.params[name]

    def set_mode(self, flight_mode: str, timeout_s: float) -> int | None:
        """Ask the vehicle to fly in ``flight_mode`` ("manual", "stabilised"): MAV_CMD_DO_SET_MODE
        (param1 base_mode MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 the mode's custom_mode), sent
        again every COMMAND_RETRY_S with the confirmation counted up, until its COMMAND_ACK. The
        MAV_RESULT of the ACK, or None without one in ``timeout_s``."""
        if self.vehicle_addr is None:
            raise NoVehicle(f"flight mode {flight_mode}: no vehicle yet (wait_vehicle first)")
        base_mode, custom_mode = set_mode_params(flight_mode)
        command = self.d.MAV_CMD_DO_SET_MODE
        self.acks.pop(command, None)
        deadline, next_send, confirmation = time.monotonic() + timeout_s, 0.0, 0
        while command not in self.acks:
            now = time.monotonic()
            if now >= deadline:
                return None
            if now >= next_send:
                self._send(self.d.MAVLink_command_long_message(OWN_SYSID, AUTOPILOT_COMPID, command,
                                                               min(confirmation, 255), base_mode, custom_mode,
                                                               0, 0, 0, 0, 0))
                confirmation, next_send = confirmation + 1, now + COMMAND_RETRY_S
            self.poll(min(0.05, max(0.0, deadline - now)))
        return self.acks[command]

    # ------------------------------------------------------------------ output
    def _send(self, msg) -> None:
        if self.vehicle_addr is None:
            return
        self.udp.sendto(pack(msg, self.encoder), self.vehicle_addr)
        self.counters.sent += 1

    def request_streams(self, off: tuple[str, ...] = ("GPS_RAW_INT", "VFR_HUD", "LOCAL_POSITION_NED",
                                                       "ADSB_VEHICLE", "SYS_STATUS", "SYSTEM_TIME")) -> None:
        """Turn off, on our link only, the own-ship streams the companion does not use."""
        d = self.d
        for name in off:
            self._send(d.MAVLink_command_long_message(OWN_SYSID, AUTOPILOT_COMPID, d.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                      getattr(d, f"MAVLINK_MSG_ID_{name}"), -1, 0, 0, 0, 0, 0))

    def request_message(self, msg_id: int) -> None:
        """MAV_CMD_REQUEST_MESSAGE ``msg_id``: the vehicle sends it once (e.g. HOME_POSITION)."""
        d = self.d
        self._send(d.MAVLink_command_long_message(OWN_SYSID, AUTOPILOT_COMPID, d.MAV_CMD_REQUEST_MESSAGE, 0, msg_id,
                                                  0, 0, 0, 0, 0, 0))

    def send_heartbeat(self, system_status: int) -> None:
        d = self.d
        self._send(d.MAVLink_heartbeat_message(d.MAV_TYPE_ONBOARD_CONTROLLER, d.MAV_AUTOPILOT_INVALID, base_mode=0,
                                               custom_mode=NO_CUSTOM_MODE, system_status=system_status,
                                               mavlink_version=3))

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
        self.udp.close()


def _source(msg) -> tuple[int, int]:
    """(sysid, compid) of a message's sender, from its MAVLink header."""
    return msg.get_srcSystem(), msg.get_srcComponent()
