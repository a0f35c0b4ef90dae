"""The ground-station monitor's model: what it hears, per vehicle, from MAVLink and zenoh.

``GroundStation`` listens like a ground station on each vehicle's ground-station stream
(udp 127.0.0.1:14550 for instance 0, ``mavlink_defs.identity.ports(N).gcs``: the SITL sends there) and subscribes to the
companions' zenoh status, events and liveliness (``modpilot/*/...``, connecting to
``tcp/127.0.0.1:7447``, ``ports(N).zenoh``). ``poll()`` reads what arrived; ``snapshot()`` is
the whole picture as plain data (the dashboard draws it, ``--json`` prints it).

Nothing here stops when a source goes away: a silent stream is shown as lost and picked up
again when packets return (a restarted SITL sends from a new port; we answer whoever sent last).
"""
from __future__ import annotations

import json
import math
import select
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from modpilot.companion.geometry import relative_geometry
from modpilot.companion.status import default_endpoint
from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import (AUTOPILOT_COMPID, COMPANION_COMPID, GCS_COMPID, GCS_SYSID, OWN_SYSID,
                                            TARGET_COMPID, TARGET_SYSID, ports)
from modpilot.mavlink_defs.modes import NO_CUSTOM_MODE, CustomMode, enum_label
from modpilot.mavlink_defs.port_holder import PortInUse
from modpilot.mavlink_defs.telemetry import decode_attitude, decode_global_position_int
from modpilot.mavlink_defs.tlog import TlogWriter
from modpilot.mavlink_defs.udp import LOOPBACK, UdpEndpoint

VEHICLE_SOURCES = ((OWN_SYSID, AUTOPILOT_COMPID), (TARGET_SYSID, TARGET_COMPID))  # whose sequence gaps count as lost
LOST_AFTER_S = 3.0  # no packet for this long: the stream is lost
RATE_WINDOW_S = 5.0
EVENT_LOG = 50


def gcs_port(instance: int) -> int:
    return ports(instance).gcs


@dataclass
class AircraftView:
    """The latest of one aircraft, SI units and degrees."""

    lat_deg: float = math.nan
    lon_deg: float = math.nan
    alt_m: float = math.nan
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    vd_mps: float = 0.0
    roll_deg: float = math.nan
    pitch_deg: float = math.nan
    heading_deg: float = math.nan
    airspeed_mps: float = math.nan
    groundspeed_mps: float = math.nan
    climb_mps: float = math.nan
    throttle_pct: float = math.nan
    time_boot_ms: int = -1
    heartbeat_wall: float = -math.inf
    position_wall: float = -math.inf

    @property
    def psi_rad(self) -> float:  # companion.geometry's Kinematics
        return math.radians(self.heading_deg) if math.isfinite(self.heading_deg) else 0.0

    @property
    def known(self) -> bool:
        return math.isfinite(self.lat_deg)

    def to_dict(self, now: float) -> dict:
        d = {k: _num(getattr(self, k)) for k in ("lat_deg", "lon_deg", "alt_m", "roll_deg", "pitch_deg",
                                                 "heading_deg", "airspeed_mps", "groundspeed_mps", "climb_mps",
                                                 "throttle_pct")}
        d["time_boot_ms"] = self.time_boot_ms
        d["heartbeat_age_s"] = _age(self.heartbeat_wall, now)
        d["position_age_s"] = _age(self.position_wall, now)
        return d


def _num(v: float) -> float | None:
    return round(v, 7) if isinstance(v, float) and math.isfinite(v) else None


def _age(wall: float, now: float) -> float | None:
    return round(now - wall, 3) if math.isfinite(wall) else None


class EventLog:
    def __init__(self):
        self.entries: deque[dict] = deque(maxlen=EVENT_LOG)

    def add(self, source: str, text: str, **fields) -> dict:
        entry = {"wall": time.time(), "source": source, "text": text, **fields}
        self.entries.append(entry)
        return entry


class MavlinkVehicle:
    """One vehicle's ground-station stream: a UDP socket (``mavlink_defs.udp``) bound where the SITL sends."""

    def __init__(self, instance: int, dialect, host: str = LOOPBACK, port: int | None = None,
                 tlog: TlogWriter | None = None, on_event=None):
        self.instance = instance
        self.d = dialect
        self.port = port if port is not None else gcs_port(instance)
        try:
            self.udp = UdpEndpoint(dialect, host, self.port, in_use="only one ground station can listen there; "
                                   "beside MAVProxy or QGroundControl fan the stream out with MAVProxy --out and "
                                   "pass --listen HOST:PORT")
        except PortInUse:
            raise
        except OSError as exc:
            raise OSError(f"cannot listen on udp {host}:{self.port}: {exc.strerror}") from None
        self.encoder = dialect.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.tlog = tlog
        self.on_event = on_event or (lambda *a, **k: None)
        self.own, self.target = AircraftView(), AircraftView()
        self.peer: tuple[str, int] | None = None
        self.received = self.bad = self.dropped = 0
        self.last_rx_wall = -math.inf
        self.lost_reported = False
        self.failsafe = False
        self.system_status: int | None = None
        self.module: dict | None = None  # the latest MODPILOT_MODULE_STATUS relayed by the vehicle
        self.plan: dict | None = None  # the vehicle's MISSION_CURRENT: its plan's item in flight (None: no plan)
        self._seq: dict[tuple[int, int], int] = {}
        self._arrivals: deque[tuple[float, str]] = deque()
        self._started_wall = time.monotonic()

    def fileno(self) -> int:
        return self.udp.fileno()

    def read(self) -> None:
        for data, addr in self.udp.datagrams():
            now = time.monotonic()
            if self.peer != addr and self.peer is not None:
                self.on_event(self.instance, "mavlink", f"telemetry now from {addr[0]}:{addr[1]} (vehicle restarted?)")
                self._seq.clear()
            self.peer = addr
            if self.lost_reported:
                self.lost_reported = False
                self.on_event(self.instance, "mavlink", "telemetry back")
            self.last_rx_wall = now
            messages, bad = self.udp.parser.parse(data)  # each datagram on its own, as the SITL and companion do
            self.bad += bad
            for msg in messages:
                self._take(msg, now)

    def _take(self, msg, now: float) -> None:
        kind = msg.get_type()
        self.received += 1
        if self.tlog is not None:
            self.tlog.write_now(bytes(msg.get_msgbuf()))
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        if src in VEHICLE_SOURCES:  # the companion's relayed reports are a subset of its sequence
            if src in self._seq:
                self.dropped += (seq - self._seq[src] - 1) % 256
            self._seq[src] = seq
        self._arrivals.append((now, kind))
        while self._arrivals and now - self._arrivals[0][0] > RATE_WINDOW_S:
            self._arrivals.popleft()
        craft = self.target if src == (TARGET_SYSID, TARGET_COMPID) else \
            self.own if src == (OWN_SYSID, AUTOPILOT_COMPID) else None
        if kind == "HEARTBEAT" and craft is not None:
            craft.heartbeat_wall = now
            if craft is self.own:
                failsafe = msg.custom_mode == CustomMode.FAILSAFE
                if failsafe != self.failsafe:
                    self.on_event(self.instance, "mavlink", "failsafe engaged" if failsafe else "failsafe cleared")
                self.failsafe, self.system_status = failsafe, msg.system_status
        elif kind == "GLOBAL_POSITION_INT" and craft is not None:
            p = decode_global_position_int(msg)
            craft.lat_deg, craft.lon_deg, craft.alt_m = p.lat_deg, p.lon_deg, p.alt_m
            craft.vn_mps, craft.ve_mps, craft.vd_mps = p.vn_mps, p.ve_mps, p.vd_mps
            craft.time_boot_ms, craft.position_wall = p.time_boot_ms, now
        elif kind == "ATTITUDE" and craft is not None:
            a = decode_attitude(msg)
            craft.roll_deg, craft.pitch_deg, craft.heading_deg = a.roll_deg, a.pitch_deg, a.heading_deg
        elif kind == "VFR_HUD" and craft is self.own:
            craft.airspeed_mps, craft.groundspeed_mps = msg.airspeed, msg.groundspeed
            craft.climb_mps, craft.throttle_pct = msg.climb, float(msg.throttle)
        elif kind == "MODPILOT_MODULE_STATUS":
            name = msg.module_name.rstrip("\x00") if isinstance(msg.module_name, str) else ""
            previous = self.module
            self.module = {"active_module": name, "module_index": msg.active_module,
                           "handovers": msg.handover_count,
                           "phase": enum_label(self.d, "MODPILOT_PHASE", msg.mission_phase),
                           "termination": enum_label(self.d, "MODPILOT_TERMINATION", msg.last_termination),
                           "steps": msg.mission_steps, "wall": now}
            if previous is not None and previous["handovers"] != msg.handover_count:
                self.on_event(self.instance, "mavlink", f"handover: {name} flying")
        elif kind == "MISSION_CURRENT" and craft is self.own:
            self.plan = None if msg.total in (0, 65535) else {
                "seq": msg.seq, "total": msg.total, "state": enum_label(self.d, "MISSION_STATE", msg.mission_state),
                "auto": msg.mission_mode == 1}
        elif kind == "MISSION_ITEM_REACHED" and craft is self.own:
            self.on_event(self.instance, "mavlink", f"plan item {msg.seq} reached")
        elif kind == "STATUSTEXT":
            text = msg.text.rstrip("\x00") if isinstance(msg.text, str) else str(msg.text)
            self.on_event(self.instance, "mavlink", f"{'companion' if src[1] == COMPANION_COMPID else 'vehicle'}: {text}")

    def heartbeat(self) -> None:
        """A ground station's HEARTBEAT to whoever sends the stream (MAV_TYPE_GCS)."""
        if self.peer is None:
            return
        msg = self.d.MAVLink_heartbeat_message(self.d.MAV_TYPE_GCS, self.d.MAV_AUTOPILOT_INVALID, base_mode=0,
                                               custom_mode=NO_CUSTOM_MODE, system_status=self.d.MAV_STATE_ACTIVE,
                                               mavlink_version=3)
        try:
            self.udp.sendto(pack(msg, self.encoder), self.peer)
        except OSError:
            pass

    def check_lost(self, now: float) -> None:
        if math.isfinite(self.last_rx_wall) and now - self.last_rx_wall > LOST_AFTER_S and not self.lost_reported:
            self.lost_reported = True
            self.on_event(self.instance, "mavlink", f"telemetry lost (nothing for {LOST_AFTER_S:g} s)")

    def rates_hz(self, now: float) -> dict[str, float]:
        window = min(RATE_WINDOW_S, max(1e-3, now - self._started_wall))
        counts: dict[str, int] = {}
        for t, kind in self._arrivals:
            if now - t <= RATE_WINDOW_S:
                counts[kind] = counts.get(kind, 0) + 1
        return {k: round(v / window, 1) for k, v in sorted(counts.items())}

    def link_state(self, now: float) -> str:
        if not math.isfinite(self.last_rx_wall):
            return "waiting"
        return "lost" if now - self.last_rx_wall > LOST_AFTER_S else "ok"

    def close(self) -> None:
        self.udp.close()


class ZenohWatcher:
    """Subscribes to every companion's status, events and liveliness on the given endpoints."""

    def __init__(self, endpoints: list[str], config_file: str | None = None, on_event=None):
        import zenoh

        self.on_event = on_event or (lambda *a, **k: None)
        self.lock = threading.Lock()
        self.status: dict[str, dict] = {}
        self.status_wall: dict[str, float] = {}
        self.alive: dict[str, bool] = {}
        if config_file:
            conf = zenoh.Config.from_file(config_file)
        else:
            conf = zenoh.Config()
            conf.insert_json5("mode", '"peer"')
            conf.insert_json5("scouting/multicast/enabled", "false")
            conf.insert_json5("connect/endpoints", json.dumps(endpoints))
            conf.insert_json5("connect/exit_on_failure", "false")  # companions come and go: keep trying
            conf.insert_json5("connect/timeout_ms", "-1")
            conf.insert_json5("listen/endpoints", "[]")
        self.session = zenoh.open(conf)
        self._handles = [
            self.session.declare_subscriber("modpilot/*/mission/status", self._on_status),
            self.session.declare_subscriber("modpilot/*/mission/events", self._on_event),
            self.session.liveliness().declare_subscriber("modpilot/*/companion", self._on_alive, history=True),
        ]

    @staticmethod
    def _vehicle(key) -> str:
        return str(key).split("/")[1]

    def _on_status(self, sample) -> None:
        try:
            status = json.loads(sample.payload.to_string())
        except ValueError:
            return
        vehicle = self._vehicle(sample.key_expr)
        with self.lock:
            self.status[vehicle] = status
            self.status_wall[vehicle] = time.monotonic()

    def _on_event(self, sample) -> None:
        try:
            event = json.loads(sample.payload.to_string())
        except ValueError:
            return
        kind = event.pop("event", "?")
        event.pop("vehicle", None)
        detail = ", ".join(f"{k}={v:.1f}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in event.items() if k != "t_ms")
        self.on_event(self._vehicle(sample.key_expr), "zenoh", f"{kind}" + (f" ({detail})" if detail else ""),
                      event=kind, data=event)

    def _on_alive(self, sample) -> None:
        import zenoh

        vehicle = self._vehicle(sample.key_expr)
        alive = sample.kind == zenoh.SampleKind.PUT
        with self.lock:
            changed = self.alive.get(vehicle) != alive
            self.alive[vehicle] = alive
        if changed:
            self.on_event(vehicle, "zenoh", "companion up" if alive else "companion gone")

    def view(self, vehicle: str, now: float) -> dict:
        with self.lock:
            status = self.status.get(vehicle)
            wall = self.status_wall.get(vehicle, -math.inf)
            alive = self.alive.get(vehicle)
        return {"alive": alive, "status": status, "status_age_s": _age(wall, now)}

    def vehicles(self) -> set[str]:
        with self.lock:
            return set(self.status) | set(self.alive)

    def close(self) -> None:
        for h in self._handles:
            try:
                h.undeclare()
            except Exception:
                pass
        self.session.close()


@dataclass
class MonitorConfig:
    instances: list[int] = field(default_factory=lambda: [0])
    listen_host: str = "127.0.0.1"
    listen_port: int | None = None  # replaces ports(instance).gcs (one instance only)
    zenoh: bool = True
    zenoh_connect: list[str] = field(default_factory=list)  # more endpoints (a router, other hosts)
    zenoh_config: str | None = None
    record: str | None = None  # folder: monitor.tlog + events.jsonl


class GroundStation:
    def __init__(self, cfg: MonitorConfig, dialect=None):
        if dialect is None:
            from modpilot.mavlink_defs import modpilot as dialect
        if cfg.listen_port is not None and len(cfg.instances) != 1:
            raise ValueError(f"--listen takes one vehicle's stream; got instances {cfg.instances}")
        if len(set(cfg.instances)) != len(cfg.instances) or any(i < 0 for i in cfg.instances):
            raise ValueError(f"instances {cfg.instances}: expected distinct numbers >= 0")
        self.cfg = cfg
        self.events = {}  # vehicle name -> EventLog
        self._events_file = None
        self.tlog = None
        if cfg.record:
            folder = Path(cfg.record)
            folder.mkdir(parents=True, exist_ok=True)
            self.tlog = TlogWriter(folder / "monitor.tlog")
            self._events_file = open(folder / "events.jsonl", "a")
        self.names = {i: f"uav{i}" for i in cfg.instances}  # the companion's default zenoh name
        self.mavlink: dict[int, MavlinkVehicle] = {}
        try:
            for i in cfg.instances:
                self.mavlink[i] = MavlinkVehicle(i, dialect, cfg.listen_host, cfg.listen_port, self.tlog,
                                                 on_event=self._event)
            self.zenoh = None
            if cfg.zenoh:
                endpoints = [default_endpoint(i) for i in cfg.instances] + list(cfg.zenoh_connect)
                self.zenoh = ZenohWatcher(endpoints, cfg.zenoh_config, on_event=self._event)
        except BaseException:
            self.close()
            raise
        self._next_heartbeat = 0.0
        self.started_wall = time.time()

    # ------------------------------------------------------------------ input
    def _event(self, who, source: str, text: str, **fields) -> None:
        vehicle = self.names.get(who, who) if isinstance(who, int) else who
        entry = self.events.setdefault(vehicle, EventLog()).add(source, text, **fields)
        if self._events_file is not None:
            self._events_file.write(json.dumps({"vehicle": vehicle, **entry}) + "\n")
            self._events_file.flush()

    def poll(self, timeout_s: float = 0.1) -> None:
        socks = list(self.mavlink.values())
        if socks:
            readable, _, _ = select.select(socks, [], [], timeout_s)
            for s in readable:
                s.read()
        else:
            time.sleep(timeout_s)
        now = time.monotonic()
        for s in socks:
            s.check_lost(now)
        if now >= self._next_heartbeat:
            for s in socks:
                s.heartbeat()
            self._next_heartbeat = now + 1.0

    def run_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.poll(min(0.1, max(0.0, deadline - time.monotonic())))

    # ------------------------------------------------------------------ output
    def snapshot(self) -> dict:
        now = time.monotonic()
        vehicles = []
        names = dict(self.names)
        for extra in sorted((self.zenoh.vehicles() if self.zenoh else set()) - set(names.values())):
            names[extra] = extra  # found on zenoh only
        for key, name in names.items():
            v = {"vehicle": name, "instance": key if isinstance(key, int) else None}
            m = self.mavlink.get(key) if isinstance(key, int) else None
            if m is not None:
                v["mavlink"] = {"listen": f"{self.cfg.listen_host}:{m.port}", "state": m.link_state(now),
                                "last_packet_age_s": _age(m.last_rx_wall, now), "received": m.received,
                                "bad": m.bad, "dropped": m.dropped, "rates_hz": m.rates_hz(now),
                                "failsafe": m.failsafe, "module": _strip_wall(m.module), "plan": m.plan}
                v["own"] = m.own.to_dict(now) if m.own.known else None
                v["target"] = m.target.to_dict(now) if m.target.known else None
                if m.own.known and m.target.known:
                    g = relative_geometry(m.own, m.target)
                    v["geometry"] = {"D_m": round(g.distance_m, 1), "AA_deg": round(math.degrees(g.aspect_angle_rad), 2),
                                     "HCA_deg": round(math.degrees(g.heading_cross_angle_rad), 2)}
                else:
                    v["geometry"] = None
            if self.zenoh is not None:
                v["companion"] = self.zenoh.view(name, now)
            log = self.events.get(name)
            v["events"] = [{k: e[k] for k in ("wall", "source", "text")} for e in (log.entries if log else [])]
            vehicles.append(v)
        return {"time_unix": round(time.time(), 3), "uptime_s": round(time.time() - self.started_wall, 2),
                "zenoh": self.zenoh is not None, "recording": self.cfg.record, "vehicles": vehicles}

    def close(self) -> None:
        for m in getattr(self, "mavlink", {}).values():
            m.close()
        if getattr(self, "zenoh", None) is not None:
            self.zenoh.close()
            self.zenoh = None
        if self.tlog is not None:
            self.tlog.close()
        if self._events_file is not None:
            self._events_file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _strip_wall(module: dict | None) -> dict | None:
    return None if module is None else {k: v for k, v in module.items() if k != "wall"}
