"""The SITL vehicle: ``sitl.world`` seen over MAVLink as a fixed-wing autopilot.

Two UDP links (``sitl.udp``): the ground-station stream (to 127.0.0.1:14550) and the
companion stream (to 127.0.0.1:14540); instance N's at ``mavlink_defs.identity.ports(N)``.
Both carry the same default streams, each link's rates settable on its own. The own-ship is sysid 1 compid 1; the
target is sysid 2 with its own HEARTBEAT, GLOBAL_POSITION_INT and ATTITUDE, mirrored on the
own-ship's stream as ADSB_VEHICLE.

Time: the world advances in ticks; streams are scheduled in whole ticks of sim time. Real
time (speed 1) and K x real time (``speed``) tick every ``tick_s`` (1/40 s = 3 JSBSim
frames, so streams up to 40 Hz). Lockstep ticks once per control period (0.2 s = 24
frames, exactly the training env's step) per valid MANUAL_CONTROL, as fast as the
companion answers; streams faster than one message per period send one per period.

Each due message is built and packed once and the same bytes go to every link it is due
on (one encoder per sysid), which halves the cost of the two default streams. A link
whose peer port has no listener (the kernel answers "port unreachable") gets only its
HEARTBEATs for the next second, then the full stream is tried again.

Control: MANUAL_CONTROL from the configured sender (sysid 1 compid 191) with ``target`` 1,
decoded by ``mavlink_defs.manual_control``. Failsafe (real-time modes): no valid input for
``FS_TIMEOUT`` s of sim time -> wings level, pitch held at the trimmed attitude, trim
throttle; HEARTBEAT system_status CRITICAL and a STATUSTEXT, both ways.
"""
from __future__ import annotations

import json
import math
import os
import select
import signal
import time
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path

from mavlink_defs import modpilot as default_dialect
from mavlink_defs.framing import pack
from mavlink_defs.identity import custom_modes, ports
from mavlink_defs.manual_control import StickCommand, manual_control_to_stick

from .fdm import Controls
from .state import FT_TO_M
from .telemetry import TelemetryBuilder
from .tlog import TlogWriter
from .udp import Endpoint, UdpLink
from .world import World

VERSION = (0, 1, 0)
CUSTOM_MODE_COMPANION, CUSTOM_MODE_FAILSAFE = custom_modes(default_dialect)  # MODPILOT_CUSTOM_MODE

# Default stream rates in Hz (sim time), the same on both links.
DEFAULT_RATES_HZ = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "SYSTEM_TIME": 1.0, "HOME_POSITION": 0.2,
    "GPS_RAW_INT": 5.0, "GLOBAL_POSITION_INT": 10.0, "LOCAL_POSITION_NED": 10.0,
    "ATTITUDE": 20.0, "VFR_HUD": 5.0, "ADSB_VEHICLE": 2.0,
    "TARGET_HEARTBEAT": 1.0, "TARGET_GLOBAL_POSITION_INT": 10.0, "TARGET_ATTITUDE": 10.0,
}
# REQUEST_DATA_STREAM (deprecated but used by MAVProxy) -> our streams
DATA_STREAMS = {
    1: ("SYS_STATUS", "GPS_RAW_INT"),  # MAV_DATA_STREAM_RAW_SENSORS / EXTENDED_STATUS
    2: ("SYS_STATUS", "GPS_RAW_INT"),
    6: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),  # POSITION
    10: ("ATTITUDE",),  # EXTRA1
    11: ("VFR_HUD",),  # EXTRA2
    12: ("SYSTEM_TIME", "HOME_POSITION"),  # EXTRA3
}


@dataclass
class VehicleConfig:
    aircraft: str = "uav_type1"
    scenario: str = "approach"
    seed: int = 0
    noise_scale: float = 0.0
    alt_offset_ft: float = 0.0
    speed: float = 1.0  # x real time
    lockstep: bool = False
    instance: int = 0  # mavlink_defs.identity.ports(instance)
    bind_host: str = "127.0.0.1"
    peer_host: str = "127.0.0.1"
    tick_s: float = 1.0 / 40.0
    control_period_s: float = 0.2  # lockstep: sim time per MANUAL_CONTROL
    failsafe_timeout_s: float = 0.5
    control_sysid: int = 1
    control_compid: int = 191
    signing_key_file: str | None = None
    tlog: str | None = None
    status_file: str | None = None
    max_sim_s: float | None = None  # stop after this much sim time

    def validate(self) -> None:
        if not self.speed > 0:
            raise ValueError(f"speed={self.speed!r}: expected a positive factor of real time")
        ports(self.instance)  # InstanceError outside 0..99
        if not self.failsafe_timeout_s > 0:
            raise ValueError(f"failsafe_timeout_s={self.failsafe_timeout_s!r}: expected > 0")


def read_signing_key(path: str) -> bytes:
    key = Path(path).read_bytes()
    if len(key) != 32:
        raise ValueError(f"signing key {path}: expected exactly 32 bytes, got {len(key)}")
    return key


class Vehicle:
    def __init__(self, cfg: VehicleConfig, dialect=None):
        cfg.validate()
        if dialect is None:
            from mavlink_defs import modpilot as dialect  # common.xml + our messages
        self.cfg, self.d = cfg, dialect
        self.tick_s = cfg.control_period_s if cfg.lockstep else cfg.tick_s
        self.world = World(cfg.aircraft, cfg.scenario, control_period_s=self.tick_s, seed=cfg.seed)
        self.state = self.world.reset(seed=cfg.seed, noise_scale=cfg.noise_scale,
                                      alt_offset_m=cfg.alt_offset_ft * FT_TO_M)
        self.trim = self.world.trim
        self.telemetry = TelemetryBuilder(dialect, self.state.own, time.time())
        key = read_signing_key(cfg.signing_key_file) if cfg.signing_key_file else None
        self.tlog = TlogWriter(cfg.tlog) if cfg.tlog else None
        self._tlog_encoders: dict[int, object] = {}
        to = ports(cfg.instance)
        self.links = [
            UdpLink("gcs", Endpoint(cfg.bind_host, 0, cfg.peer_host, to.gcs), dialect, key, self.tlog),
            UdpLink("companion", Endpoint(cfg.bind_host, 0, cfg.peer_host, to.companion), dialect, key, self.tlog),
        ]
        # Stream schedules count whole ticks: no float drift, and in lockstep a message due
        # at the end of a control period is always sent before the vehicle waits again.
        self.intervals = {link.name: {k: self._ticks_of(1.0 / v) for k, v in DEFAULT_RATES_HZ.items()}
                          for link in self.links}
        self.next_due = {link.name: dict.fromkeys(DEFAULT_RATES_HZ, 0) for link in self.links}
        # The flight record hears every stream at its default rate, listener or not.
        self.intervals["tlog"] = {k: self._ticks_of(1.0 / v) for k, v in DEFAULT_RATES_HZ.items()}
        self.next_due["tlog"] = dict.fromkeys(DEFAULT_RATES_HZ, 0)
        self.params = {"FS_TIMEOUT": cfg.failsafe_timeout_s, "MC_SYSID": float(cfg.control_sysid),
                       "MC_COMPID": float(cfg.control_compid), "SIM_SPEED": cfg.speed,
                       "SIM_SEED": float(cfg.seed)}
        self.writable = {"FS_TIMEOUT", "MC_SYSID", "MC_COMPID"}
        self.stick = StickCommand(0.0, 0.0, 0.0, self.trim.throttle_norm)
        self.last_control_s = 0.0
        self.failsafe = False
        self.ticks = 0
        self.pending_ticks = 0
        self.manual_controls = 0
        self.handovers_seen = 0
        self.lag_s: deque[float] = deque(maxlen=200_000)
        self.busy_s = 0.0
        self._running = True
        self._started_wall = time.perf_counter()

    # ------------------------------------------------------------------ time
    @property
    def sim_s(self) -> float:
        return self.world.time_s

    def stop(self, *_args) -> None:
        self._running = False

    def run(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.stop)
        self._emit_due(force=True)  # the whole picture at t = 0: nobody has to wait a period
        last_status = time.perf_counter()
        try:
            while self._running:
                if self.cfg.lockstep:
                    self._lockstep_once()
                else:
                    self._realtime_once()
                now = time.perf_counter()
                if now - last_status >= 1.0:
                    last_status = now
                    self.write_status()
                if self.cfg.max_sim_s is not None and self.sim_s >= self.cfg.max_sim_s - 1e-9:
                    break
        finally:
            self.close()

    def _wait_and_read(self, timeout_s: float) -> None:
        if timeout_s > 0:
            try:
                select.select(self.links, [], [], timeout_s)
            except InterruptedError:
                return
        for link in self.links:
            for msg in link.poll(self.sim_s):
                self._handle(link, msg)

    def _realtime_once(self) -> None:
        # select() wakes up late by up to a few ms: the last stretch before a tick (1.5 ms,
        # at most a tenth of a tick, so fast speed factors do not burn a core) is spun.
        period = self.tick_s / self.cfg.speed
        due_wall = self._started_wall + (self.ticks + 1) * period
        self._wait_and_read(due_wall - time.perf_counter() - min(0.0015, 0.1 * period))
        while time.perf_counter() < due_wall:
            pass
        now = time.perf_counter()
        self.lag_s.append(now - due_wall)
        self._tick()

    def _lockstep_once(self) -> None:
        if self.pending_ticks == 0:
            before = time.perf_counter()
            self._wait_and_read(1.0)
            if self.pending_ticks == 0 and time.perf_counter() - before >= 1.0:
                self._emit_idle()  # waiting for the companion: keep the vehicle visible
            return
        while self.pending_ticks > 0 and self._running:
            self.pending_ticks -= 1
            self._tick()

    # ------------------------------------------------------------------ one tick
    def _tick(self) -> None:
        started = time.perf_counter()
        if not self.cfg.lockstep and self.sim_s - self.last_control_s > self.params["FS_TIMEOUT"] + 1e-9:
            if not self.failsafe:
                self.failsafe = True
                self._broadcast_text(self.d.MAV_SEVERITY_CRITICAL,
                                     f"Failsafe: no MANUAL_CONTROL for {self.params['FS_TIMEOUT']:g} s, wings level")
        controls = self._failsafe_controls() if self.failsafe else Controls(**self.stick._asdict())
        self.state = self.world.step(controls)
        self.ticks += 1
        self._emit_due()
        self.busy_s += time.perf_counter() - started

    def _failsafe_controls(self) -> Controls:
        """Wings level, pitch held at the trimmed attitude, trim throttle (elevator +1 = nose down)."""
        own = self.state.own
        clip = lambda v: max(-1.0, min(1.0, v))  # noqa: E731
        return Controls(aileron_norm=clip(-1.5 * own.phi_rad - 0.5 * own.p_rps),
                        elevator_norm=clip(2.0 * (own.theta_rad - self.trim.theta_rad) + 1.0 * own.q_rps),
                        rudder_norm=clip(-0.5 * own.r_rps), throttle_norm=self.trim.throttle_norm)

    # ------------------------------------------------------------------ output
    def _build(self, stream: str):
        t, own, tgt, tb = self.sim_s, self.state.own, self.state.target, self.telemetry
        if stream == "HEARTBEAT":
            status = self.d.MAV_STATE_CRITICAL if self.failsafe else self.d.MAV_STATE_ACTIVE
            return tb.heartbeat(status, CUSTOM_MODE_FAILSAFE if self.failsafe else CUSTOM_MODE_COMPANION), 1
        if stream == "TARGET_HEARTBEAT":
            return tb.heartbeat(self.d.MAV_STATE_ACTIVE, 0), 2
        if stream == "TARGET_GLOBAL_POSITION_INT":
            return tb.global_position_int(t, tgt), 2
        if stream == "TARGET_ATTITUDE":
            return tb.attitude(t, tgt), 2
        builders = {
            "SYS_STATUS": lambda: tb.sys_status(self._load_permille(), self._drop_rate(), self._errors()),
            "SYSTEM_TIME": lambda: tb.system_time(t), "HOME_POSITION": lambda: tb.home_position(t),
            "GPS_RAW_INT": lambda: tb.gps_raw_int(t, own), "GLOBAL_POSITION_INT": lambda: tb.global_position_int(t, own),
            "LOCAL_POSITION_NED": lambda: tb.local_position_ned(t, own), "ATTITUDE": lambda: tb.attitude(t, own),
            "VFR_HUD": lambda: tb.vfr_hud(own, self.trim.throttle_norm if self.failsafe else self.stick.throttle_norm),
            "ADSB_VEHICLE": lambda: tb.adsb_vehicle(tgt),
        }
        return builders[stream](), 1

    def _ticks_of(self, interval_s: float) -> int:
        return max(1, round(interval_s / self.tick_s))

    def _emit_due(self, force: bool = False) -> None:
        t, now = self.sim_s, self.ticks
        listening = [link for link in self.links if link.has_listener]
        for stream in DEFAULT_RATES_HZ:
            targets = []
            for link in listening if stream not in ("HEARTBEAT", "TARGET_HEARTBEAT") else self.links:
                if self._due(link.name, stream, now, force):
                    targets.append(link)
            record = self.tlog is not None and self._due("tlog", stream, now, force)
            if targets or record:
                msg, sysid = self._build(stream)
                for link in targets:  # each link its own sequence numbers: a gap means a lost packet
                    link.send_bytes(link.pack(msg, sysid, 1), t, log=False)
                if record:
                    self.tlog.write(t, self._tlog_pack(msg, sysid))

    def _tlog_pack(self, msg, sysid: int) -> bytes:
        """The flight record's copy of a stream message, with its own sequence numbers."""
        if sysid not in self._tlog_encoders:
            self._tlog_encoders[sysid] = self.d.MAVLink(None, srcSystem=sysid, srcComponent=1)
        return pack(msg, self._tlog_encoders[sysid])

    def _due(self, name: str, stream: str, now: int, force: bool) -> bool:
        """Is ``stream`` due on ``name`` at tick ``now``? If so, schedule its next time."""
        interval = self.intervals[name][stream]
        due = self.next_due[name]
        if interval is None or (now < due[stream] and not force):
            return False
        due[stream] = max(due[stream] + interval, now + 1)
        return True

    def _emit_idle(self) -> None:
        """Lockstep, waiting: the whole current picture again (every stream once), outside the
        schedule, so that a companion that starts after the vehicle can begin."""
        for stream in DEFAULT_RATES_HZ:
            msg, sysid = self._build(stream)
            for link in self.links:
                link.send_bytes(link.pack(msg, sysid, 1), self.sim_s, log=False)

    def _broadcast_text(self, severity: int, text: str) -> None:
        for link in self.links:
            link.send(self.telemetry.statustext(severity, text), 1, 1, self.sim_s)

    def _load_permille(self) -> int:
        wall = time.perf_counter() - self._started_wall
        return int(min(1000, 1000 * self.busy_s / wall)) if wall > 0 else 0

    def _errors(self) -> int:
        keys = ("bad_crc", "bad_data", "unknown_msgid", "unsigned", "bad_signature", "replayed")
        return min(65535, sum(link.counters[k] for link in self.links for k in keys))

    def _drop_rate(self) -> int:
        total = sum(link.counters["datagrams"] for link in self.links)
        return int(10000 * self._errors() / total) if total else 0

    # ------------------------------------------------------------------ input
    def _handle(self, link: UdpLink, msg) -> None:
        kind = msg.get_type()
        target = getattr(msg, "target_system", getattr(msg, "target", None))
        if kind != "HEARTBEAT" and target not in (None, 0, 1) and not (target == 2 and kind == "COMMAND_LONG"):
            link.counters["other_sysid"] += 1
            return
        handler = getattr(self, "_on_" + kind.lower(), None)
        if handler is None:
            link.counters["ignored"] += 1
            return
        handler(link, msg)

    def _on_heartbeat(self, link, msg) -> None:
        link.counters["heartbeats_in"] += 1

    def _on_manual_control(self, link, msg) -> None:
        if msg.target != 1:
            link.counters["other_sysid"] += 1
            return
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (int(self.params["MC_SYSID"]), int(self.params["MC_COMPID"])):
            link.counters["unauthorized_control"] += 1
            return
        self.stick, clamped = manual_control_to_stick(msg.x, msg.y, msg.z, msg.r, self.stick)
        link.counters["clamped_axes"] += clamped
        link.counters["manual_control"] += 1
        self.manual_controls += 1
        self.last_control_s = self.sim_s
        if self.failsafe:
            self.failsafe = False
            self._broadcast_text(self.d.MAV_SEVERITY_NOTICE, "Failsafe cleared: MANUAL_CONTROL resumed")
        if self.cfg.lockstep:
            self.pending_ticks += 1

    def _on_modpilot_module_status(self, link, msg) -> None:
        """The companion reports its modules (our dialect): a new handover starts the target's
        next scripted manoeuvre (the scenario's ``after_handover``), as in the training env."""
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (int(self.params["MC_SYSID"]), int(self.params["MC_COMPID"])):
            link.counters["unauthorized_control"] += 1
            return
        while self.handovers_seen < msg.handover_count:
            self.handovers_seen += 1
            self.world.handover()
        self._forward(link, msg)

    def _on_statustext(self, link, msg) -> None:
        self._forward(link, msg)

    def _forward(self, came_on: UdpLink, msg) -> None:
        """Relay the companion's reports to the other links (the ground station sees the mission
        phase and the handovers without zenoh), as an autopilot routes its companion's messages."""
        data = bytes(msg.get_msgbuf())
        for other in self.links:
            if other is not came_on:
                other.send_bytes(data, self.sim_s, log=False)

    def _on_command_long(self, link, msg) -> None:
        d = self.d
        result = d.MAV_RESULT_ACCEPTED
        if msg.target_system == 2:  # the target aircraft: only its stream rates can be set
            result = (self._set_interval(link, int(msg.param1), msg.param2, prefix="TARGET_")
                      if msg.command == d.MAV_CMD_SET_MESSAGE_INTERVAL else d.MAV_RESULT_UNSUPPORTED)
            link.send(self.telemetry.command_ack(msg.command, result, msg.get_srcSystem(), msg.get_srcComponent()),
                      2, 1, self.sim_s)
            return
        if msg.command == d.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(link, int(msg.param1), msg.param2)
        elif msg.command == d.MAV_CMD_REQUEST_MESSAGE:
            result = self._send_once(link, int(msg.param1))
        elif msg.command == d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            link.send(self.telemetry.autopilot_version(VERSION), 1, 1, self.sim_s)
        else:
            result = d.MAV_RESULT_UNSUPPORTED
        link.send(self.telemetry.command_ack(msg.command, result, msg.get_srcSystem(), msg.get_srcComponent()),
                  1, 1, self.sim_s)

    _on_command_int = _on_command_long

    def _stream_of(self, msg_id: int, prefix: str = "") -> str | None:
        for stream in DEFAULT_RATES_HZ:
            if stream.startswith("TARGET_") != bool(prefix):
                continue
            if getattr(self.d, f"MAVLINK_MSG_ID_{stream.removeprefix(prefix)}", None) == msg_id:
                return stream
        return None

    def _set_interval(self, link, msg_id: int, interval_us: float, prefix: str = "") -> int:
        stream = self._stream_of(msg_id, prefix)
        if stream is None:
            return self.d.MAV_RESULT_DENIED
        if interval_us == -1:
            self.intervals[link.name][stream] = None
        elif interval_us == 0:
            self.intervals[link.name][stream] = self._ticks_of(1.0 / DEFAULT_RATES_HZ[stream])
        elif interval_us > 0:  # rounded to whole ticks (1/40 s; lockstep: 0.2 s)
            self.intervals[link.name][stream] = self._ticks_of(interval_us / 1e6)
        else:
            return self.d.MAV_RESULT_DENIED
        self.next_due[link.name][stream] = self.ticks
        return self.d.MAV_RESULT_ACCEPTED

    def _send_once(self, link, msg_id: int) -> int:
        d = self.d
        if msg_id == d.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            link.send(self.telemetry.autopilot_version(VERSION), 1, 1, self.sim_s)
            return d.MAV_RESULT_ACCEPTED
        stream = self._stream_of(msg_id)
        if stream is None:
            return d.MAV_RESULT_DENIED
        msg, sysid = self._build(stream)
        link.send(msg, sysid, 1, self.sim_s)
        return d.MAV_RESULT_ACCEPTED

    def _on_request_data_stream(self, link, msg) -> None:
        streams = DEFAULT_RATES_HZ if msg.req_stream_id == 0 else DATA_STREAMS.get(msg.req_stream_id, ())
        for stream in streams:
            if stream.startswith("TARGET_") or stream == "HEARTBEAT":
                continue
            rate = msg.req_message_rate
            self.intervals[link.name][stream] = (None if not msg.start_stop else
                                                 self._ticks_of(1.0 / DEFAULT_RATES_HZ[stream]) if rate <= 0 else
                                                 self._ticks_of(1.0 / rate))
            self.next_due[link.name][stream] = self.ticks

    def _param(self, link, name: str) -> None:
        names = sorted(self.params)
        link.send(self.telemetry.param_value(name, self.params[name], self.d.MAV_PARAM_TYPE_REAL32, len(names),
                                             names.index(name)), 1, 1, self.sim_s)

    def _on_param_request_list(self, link, msg) -> None:
        for name in sorted(self.params):
            self._param(link, name)

    def _on_param_request_read(self, link, msg) -> None:
        names = sorted(self.params)
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        if msg.param_index >= 0 and msg.param_index < len(names):
            name = names[msg.param_index]
        if name in self.params:
            self._param(link, name)
        else:
            link.counters["unknown_param"] += 1

    def _on_param_set(self, link, msg) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        if name not in self.params:
            link.counters["unknown_param"] += 1
            return
        value = float(msg.param_value)
        valid = math.isfinite(value) and (value > 0 if name == "FS_TIMEOUT" else 0 <= value <= 255)
        if name in self.writable and valid:
            self.params[name] = value
        else:
            self._broadcast_text(self.d.MAV_SEVERITY_WARNING, f"PARAM_SET {name}={value:g} refused")
        self._param(link, name)  # the protocol's answer: the value now in force

    def _on_timesync(self, link, msg) -> None:
        if msg.tc1 == 0:  # a request: answer with our (sim) clock in ns
            link.send(self.telemetry.timesync(int(self.sim_s * 1e9), msg.ts1), 1, 1, self.sim_s)

    # ------------------------------------------------------------------ status
    def status(self) -> dict:
        lags = sorted(self.lag_s)

        def pct(q):
            return lags[min(len(lags) - 1, int(q * len(lags)))] * 1000 if lags else None
        return {
            "sim_time_s": self.sim_s, "wall_s": time.perf_counter() - self._started_wall,
            "mode": "lockstep" if self.cfg.lockstep else "realtime", "speed": self.cfg.speed,
            "failsafe": self.failsafe, "manual_control": self.manual_controls, "ticks": self.ticks,
            "ports": {link.name: {"bound": link.bound_port, "peer": link.peer[1]} for link in self.links},
            "lag_ms": {"p50": pct(0.5), "p99": pct(0.99), "max": lags[-1] * 1000 if lags else None},
            "load_permille": self._load_permille(),
            "links": {link.name: dict(link.counters) for link in self.links},
            "config": asdict(self.cfg),
        }

    def write_status(self) -> None:
        if not self.cfg.status_file:
            return
        path = Path(self.cfg.status_file)
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(self.status(), indent=2))
        tmp.replace(path)

    def close(self) -> None:
        self.write_status()
        if self.tlog is not None:
            self.tlog.close()
        for link in self.links:
            link.close()
