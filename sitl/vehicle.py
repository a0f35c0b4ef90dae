"""The SITL vehicle: ``sitl.world`` seen over MAVLink as a fixed-wing autopilot.

Two UDP links (``sitl.udp``): the ground-station stream (to 127.0.0.1:14550) and the
companion stream (to 127.0.0.1:14540); instance N's at ``mavlink_defs.identity.ports(N)``.
While it runs, the vehicle holds its instance's port ``identity.sitl_lock_port(N)``, so a
second SITL of one instance fails to start with :class:`~mavlink_defs.port_holder.PortInUse`.
Both links carry the same default streams (``sitl.streams``), each link's rates settable on
its own.
The own-ship is sysid 1 compid 1; the target is sysid 2 with its own HEARTBEAT,
GLOBAL_POSITION_INT and ATTITUDE, mirrored on the own-ship's stream as ADSB_VEHICLE.

Time: the world advances in ticks; streams are scheduled in whole ticks of sim time. Real
time (speed 1) and K x real time (``speed``) tick every ``tick_s`` (1/40 s = 3 JSBSim
frames, so streams up to 40 Hz), paced by ``sitl.loop``. Lockstep ticks once per control
period (0.2 s = 24 frames, exactly the training env's step) per valid MANUAL_CONTROL, as
fast as the companion answers; streams faster than one message per period send one per
period.

Each due message is built and packed once and the same bytes go to every link it is due
on (one encoder per sysid), which halves the cost of the two default streams. A link
whose peer port has no listener (the kernel answers "port unreachable") gets only its
HEARTBEATs for the next second, then the full stream is tried again.

Control: MANUAL_CONTROL from the configured sender (by default the companion,
``identity.OWN_SYSID`` / ``COMPANION_COMPID``) with ``target`` ``OWN_SYSID``,
decoded by ``mavlink_defs.manual_control``. Failsafe (``sitl.failsafe``, real-time modes):
no valid input for ``FS_TIMEOUT`` s of sim time -> wings level, pitch held at the trimmed
attitude, trim throttle; HEARTBEAT system_status CRITICAL and a STATUSTEXT, both ways.

Flight modes (``sitl.services.modes``): MANUAL (direct stick, the default) and, for an aircraft
with a stabilised.toml, STABILISED (the World's inner loops, ``sitl.stabilised``), selected with
MAV_CMD_DO_SET_MODE or SET_MODE and answered with COMMAND_ACK; ``modes`` (``--modes``) limits
them. HEARTBEAT custom_mode shows the mode in force (``mavlink_defs.modes.CustomMode``: ArduPlane's
numbers, so ground stations name it), FAILSAFE while the failsafe flies; the selected mode
applies again when MANUAL_CONTROL returns.

The link (``link``, ``--link``: a ``[link]`` table, ``sitl.link_spec``): one link model drawn per
flight from the vehicle's seed and run each tick (``sitl.link_model``, the code the training env
runs) degrades the companion stream alone: its state streams (``streams.STATE_STREAMS``: the
own-ship's GLOBAL_POSITION_INT, ATTITUDE, ..., the target's sysid 2 GLOBAL_POSITION_INT and
ATTITUDE, ADSB_VEHICLE with ``tslc`` the held report's age) are built from the delayed, held,
noisy picture, at their usual rates and stamped with the sim time they are sent at (an autopilot
streams the estimate it has; a dropout freezes what it carries). The ground-station stream, the
flight record (``tlog``) and the world stay true.

Requests (``sitl.services``): parameters, commands, the mission protocol of an empty store,
TIMESYNC and MAVFTP (refused with a NAK: no files are served), answered on the link they came
from; what a ground station's first conversation asks and gets is tabled in
``docs/ground-station.md``.
"""
from __future__ import annotations

import errno
import json
import os
import select
import signal
import socket
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from modpilot.mavlink_defs import modpilot as default_dialect
from modpilot.mavlink_defs.identity import (AUTOPILOT_COMPID, BROADCAST, COMPANION_COMPID, OWN_SYSID, TARGET_SYSID,
                                            check_run_id, ports, sitl_lock_port)
from modpilot.mavlink_defs.flight_modes import AUTO
from modpilot.mavlink_defs.modes import CustomMode, set_mode_params, vehicle_mode
from modpilot.mavlink_defs.port_holder import PortInUse, describe_holder
from modpilot.mavlink_defs.signing import read_signing_key
from modpilot.mavlink_defs.tlog import TlogWriter

from .control import ControlInput
from .link_model import LINK_SEED_SALT, Link, LinkModel
from .link_spec import LinkFamily, load_link
from .loop import Pacer
from .outbox import Outbox
from .services import (CommandService, MissionService, ModeService, ParameterService, ftp_reply, protocol_version,
                       timesync_reply, vehicle_modes, vehicle_parameters)
from .services.params import param_name
from .services.protocol_version import MSG_ID as PROTOCOL_VERSION_ID
from .state import FT_TO_M
from .streams import DEFAULT_RATES_HZ, StreamSchedule, stream_ids
from .telemetry import TelemetryBuilder
from .udp import Endpoint, UdpLink
from .world import World

VERSION = (0, 1, 0)
ERROR_COUNTERS = ("bad_crc", "bad_data", "unknown_msgid", "truncated", "unsigned", "bad_signature", "replayed")


@dataclass
class VehicleConfig:
    aircraft: str = "uav_type1"
    scenario: str = "approach"
    seed: int = 0
    noise_scale: float = 0.0
    alt_offset_ft: float = 0.0
    speed: float = 1.0  # x real time
    lockstep: bool = False
    instance: int = 0  # mavlink_defs.identity.ports(instance) and sitl_lock_port(instance)
    bind_host: str = "127.0.0.1"
    peer_host: str = "127.0.0.1"
    tick_s: float = 1.0 / 40.0
    control_period_s: float = 0.2  # lockstep: sim time per MANUAL_CONTROL
    failsafe_timeout_s: float = 0.5
    control_sysid: int = OWN_SYSID  # who may fly the vehicle (MC_SYSID / MC_COMPID): the companion
    control_compid: int = COMPANION_COMPID
    signing_key_file: str | None = None
    tlog: str | None = None
    status_file: str | None = None
    max_sim_s: float | None = None  # stop after this much sim time
    run_id: int | None = None  # reported as MP_RUN_ID (identity.RUN_ID_PARAM); None: 0
    modes: tuple[str, ...] | None = None  # the flight modes it flies (mavlink_defs.flight_modes); None: the aircraft's
    link: str | None = None  # the companion stream's link: a [link] TOML file or its JSON (sitl.link_spec); None: true

    def validate(self) -> None:
        if not self.speed > 0:
            raise ValueError(f"speed={self.speed!r}: expected a positive factor of real time")
        ports(self.instance)  # InstanceError outside 0..99
        if not self.failsafe_timeout_s > 0:
            raise ValueError(f"failsafe_timeout_s={self.failsafe_timeout_s!r}: expected > 0")
        if self.run_id is not None:
            check_run_id(self.run_id)


def hold_instance(cfg: VehicleConfig) -> socket.socket:
    """Bind the instance's lock port (``identity.sitl_lock_port``) for the vehicle's lifetime.
    Raises PortInUse, naming the holder, when another process (e.g. a stray SITL) has it."""
    port = sitl_lock_port(cfg.instance)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((cfg.bind_host, port))
    except OSError as exc:
        sock.close()
        if exc.errno != errno.EADDRINUSE:
            raise
        raise PortInUse(f"{describe_holder(cfg.bind_host, port)}: SITL instance {cfg.instance} holds this port "
                        f"while it runs; stop that process or run another --instance") from None
    return sock


def open_links(cfg: VehicleConfig, dialect, key: bytes | None) -> list[UdpLink]:
    """The ground-station and companion links, each from a fresh port, to ``ports(instance)``."""
    to = ports(cfg.instance)
    links: list[UdpLink] = []
    try:
        for name, peer_port in (("gcs", to.gcs), ("companion", to.companion)):
            links.append(UdpLink(name, Endpoint(cfg.bind_host, 0, cfg.peer_host, peer_port), dialect, key))
    except BaseException:
        for link in links:
            link.close()
        raise
    return links


class Vehicle:
    """The world, its two links and the services that answer them; ``run()`` flies it.

    ``report``: called with one line of text when who flies the vehicle changes -- the failsafe
    takes over (no MANUAL_CONTROL: the companion stopped, or none came yet) or hands back -- for
    a person watching the SITL's output (``modpilot sitl`` prints it); None: nothing is said."""

    def __init__(self, cfg: VehicleConfig, dialect=None, report: Callable[[str], None] | None = None):
        cfg.validate()
        self.cfg, self.d = cfg, dialect if dialect is not None else default_dialect
        self.report = report
        self.link_family: LinkFamily | None = load_link(cfg.link) if cfg.link else None  # a bad file: at once
        key = read_signing_key(cfg.signing_key_file) if cfg.signing_key_file else None
        self._lock = hold_instance(cfg)  # first: a stray SITL is named before JSBSim loads
        self.links: list[UdpLink] = []
        try:
            self.links = open_links(cfg, self.d, key)
            self._setup(cfg)
        except BaseException:
            self.close()
            raise

    def _setup(self, cfg: VehicleConfig) -> None:
        d = self.d
        self.modes = ModeService(d, vehicle_modes(cfg.aircraft, cfg.modes))  # before JSBSim loads: a bad --modes
        self.tlog = TlogWriter(cfg.tlog) if cfg.tlog else None
        for link in self.links:
            link.tlog = self.tlog
        self.tick_s = cfg.control_period_s if cfg.lockstep else cfg.tick_s
        self._last_wait_emit = time.perf_counter()  # lockstep: when the picture was last sent while waiting
        self.world = World(cfg.aircraft, cfg.scenario, control_period_s=self.tick_s, seed=cfg.seed)
        self.state = self.world.reset(seed=cfg.seed, noise_scale=cfg.noise_scale,
                                      alt_offset_m=cfg.alt_offset_ft * FT_TO_M)
        self.trim = self.world.trim
        self._start_link(cfg.seed)
        self.telemetry = TelemetryBuilder(d, self.state.own, time.time())
        # The flight record ("tlog") hears every stream at its default rate, listener or not.
        self.schedule = StreamSchedule(self.tick_s, [link.name for link in self.links] + ["tlog"], d)
        self.outbox = Outbox(d, self.links, self.schedule, self.tlog,
                             degraded=frozenset({"companion"}) if self.link is not None else frozenset())
        self.params = ParameterService(d, vehicle_parameters(
            failsafe_timeout_s=cfg.failsafe_timeout_s, control_sysid=cfg.control_sysid,
            control_compid=cfg.control_compid, speed=cfg.speed, seed=cfg.seed, aircraft=cfg.aircraft,
            run_id=cfg.run_id))
        self.control = ControlInput(self.trim, (cfg.control_sysid, cfg.control_compid), cfg.failsafe_timeout_s,
                                    cfg.lockstep)
        ids = stream_ids(d)
        own_once = {d.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda: self.telemetry.autopilot_version(VERSION),
                    PROTOCOL_VERSION_ID: lambda: protocol_version(d)}
        self.commands = {
            OWN_SYSID: CommandService(d, self.schedule, {i: s for (i, tgt), s in ids.items() if not tgt},
                                      self._build_for, own_once, set_mode=self._set_mode,
                                      more={d.MAV_CMD_MISSION_START: self._mission_start,
                                            d.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current}),
            TARGET_SYSID: CommandService(d, self.schedule, {i: s for (i, tgt), s in ids.items() if tgt},
                                         self._build_for),
        }
        own = self.state.own  # home: where the flight began (HOME_POSITION)
        self.missions = MissionService(d, (own.lat_deg, own.lon_deg, own.alt_m), broadcast=self._broadcast_all,
                                       in_auto=lambda: self.control.flight_mode == AUTO,
                                       is_control_sender=self.control.from_sender)
        self.target_missions = MissionService(d, (own.lat_deg, own.lon_deg, own.alt_m), stores=False)
        self._handlers = {
            "HEARTBEAT": self._on_heartbeat, "MANUAL_CONTROL": self._on_manual_control,
            "MODPILOT_MODULE_STATUS": self._on_modpilot_module_status, "STATUSTEXT": self._forward,
            "COMMAND_LONG": self._on_command, "COMMAND_INT": self._on_command,
            "PARAM_REQUEST_LIST": self._on_param_request_list, "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set, "TIMESYNC": self._on_timesync,
            "REQUEST_DATA_STREAM": self._on_request_data_stream, "SYSTEM_TIME": self._on_system_time,
            "SET_MODE": self._on_set_mode, "FILE_TRANSFER_PROTOCOL": self._on_file_transfer,
            **dict.fromkeys(MissionService.MESSAGES, self._on_mission),
        }
        # What the target (sysid 2) answers: its stream rates and messages, an empty mission store.
        self._target_kinds = frozenset({"COMMAND_LONG", "COMMAND_INT", *MissionService.MESSAGES})
        self.ticks = 0
        self.busy_s = 0.0
        self._running = True
        self._started_wall = time.perf_counter()
        self.pacer = Pacer(self.tick_s, cfg.speed)

    def _start_link(self, seed: int) -> None:
        """This flight's companion-stream link, drawn from the vehicle's seed (as the env draws from its episode's)."""
        self.link_model: LinkModel | None = None
        self.link_drawn: dict = {}
        self.link: Link | None = None
        self.seen = (self.state.own, self.state.target)  # what the companion stream shows
        if self.link_family is None:
            return
        rng = np.random.default_rng(seed ^ LINK_SEED_SALT)
        self.link_model, self.link_drawn = self.link_family.draw_recorded(rng)
        self.link = Link(self.link_model, rng)
        self.seen = self.link.reset(self.sim_s, self.state.own, self.state.target)

    def _params_changed(self) -> None:
        v = self.params.values
        self.control.failsafe_timeout_s = v["FS_TIMEOUT"]
        self.control.sender = (int(v["MC_SYSID"]), int(v["MC_COMPID"]))

    # ------------------------------------------------------------------ the loop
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
                    self.pacer.wait_for_tick(self.ticks, self._wait_and_read)
                    self._tick()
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
        for link, messages in self.missions.poll():  # an upload's request again, or its end
            self._reply(link, messages)

    def _lockstep_once(self) -> None:
        control = self.control
        if control.pending_ticks == 0:
            self._wait_and_read(1.0)
            # waiting for the companion: stay visible, every stream once a second of waiting --
            # counted from the last emission, not from the last datagram (a companion's
            # HEARTBEAT or PARAM_REQUEST_READ each second must not keep the picture from it)
            now = time.perf_counter()
            if control.pending_ticks == 0 and now - self._last_wait_emit >= 1.0:
                self.outbox.emit_all(self.sim_s, self._build)
                self._last_wait_emit = now
            return
        self._last_wait_emit = time.perf_counter()
        while control.pending_ticks > 0 and self._running:
            control.pending_ticks -= 1
            self._tick()

    def _tick(self) -> None:
        started = time.perf_counter()
        if self.control.engage_if_silent(self.sim_s):
            self._broadcast_text(self.d.MAV_SEVERITY_CRITICAL, f"Failsafe: no MANUAL_CONTROL for "
                                 f"{self.control.failsafe_timeout_s:g} s, wings level")
            self._say_failsafe()
        self.world.set_flight_mode(self.control.world_mode)  # a change (failsafe, DO_SET_MODE) restarts the loops
        self.state = self.world.step(self.control.controls(self.state.own))
        if self.missions.progress.active:  # the plan's items, reached where the vehicle flies
            self.missions.reached(self.missions.progress.step(self.sim_s, self.state.own.lat_deg,
                                                              self.state.own.lon_deg))
        if self.link is not None:
            self.seen = self.link.observe(self.sim_s, self.state.own, self.state.target)
        self.ticks += 1
        self._emit_due()
        self.busy_s += time.perf_counter() - started

    # ------------------------------------------------------------------ output
    def _build_for(self, stream: str, link: str):
        """The message of ``stream`` now, as link ``link`` gets it (a request's answer)."""
        return self._build(stream, self.outbox.sees_degraded(link, stream))[0]

    def _build(self, stream: str, seen: bool = False):
        """(message, sysid) of ``stream`` now: from the true states, or (``seen``) what the link shows."""
        build = _BUILDERS.get(stream)
        if build is None:
            raise KeyError(f"stream {stream!r}: expected one of {', '.join(DEFAULT_RATES_HZ)}")
        own, tgt = self.seen if seen else (self.state.own, self.state.target)
        return build(self, self.telemetry, self.sim_s, own, tgt, seen)

    def _heartbeat(self):
        failsafe = self.control.failsafe  # system_status and custom_mode say who flies, and how
        status = self.d.MAV_STATE_CRITICAL if failsafe else self.d.MAV_STATE_ACTIVE
        mode = CustomMode.FAILSAFE if failsafe else vehicle_mode(self.control.flight_mode)
        return self.telemetry.heartbeat(status, mode)

    def _emit_due(self, force: bool = False) -> None:
        self.outbox.emit_due(self.ticks, self.sim_s, self._build, force)

    def _reply(self, link: UdpLink, messages: list, sysid: int = OWN_SYSID) -> None:
        self.outbox.reply(link, messages, sysid, self.sim_s)

    def _broadcast_all(self, messages: list) -> None:
        for msg in messages:
            self.outbox.broadcast(msg, OWN_SYSID, self.sim_s)

    def _broadcast_text(self, severity: int, text: str) -> None:
        self.outbox.broadcast(self.telemetry.statustext(severity, text), OWN_SYSID, self.sim_s)

    def _load_permille(self) -> int:
        wall = time.perf_counter() - self._started_wall
        return int(min(1000, 1000 * self.busy_s / wall)) if wall > 0 else 0

    def _errors(self) -> int:
        return min(65535, sum(link.counters[k] for link in self.links for k in ERROR_COUNTERS))

    def _drop_rate(self) -> int:
        total = sum(link.counters["datagrams"] for link in self.links)
        return int(10000 * self._errors() / total) if total else 0

    # ------------------------------------------------------------------ input
    def _handle(self, link: UdpLink, msg) -> None:
        """Route one received message: to the own-ship's handlers, the target's, or nowhere (counted)."""
        kind = msg.get_type()
        target = getattr(msg, "target_system", getattr(msg, "target", None))
        if kind != "HEARTBEAT" and target not in (None, BROADCAST, OWN_SYSID):
            if target == TARGET_SYSID and kind in self._target_kinds:
                self._on_target(link, msg, kind)
            else:
                link.counters["other_sysid"] += 1
            return
        if getattr(msg, "target_component", BROADCAST) not in (BROADCAST, AUTOPILOT_COMPID):
            link.counters["other_component"] += 1  # e.g. the companion's (COMPANION_COMPID): not ours to answer
            return
        handler = self._handlers.get(kind)
        if handler is None:
            link.counters["ignored"] += 1
            return
        handler(link, msg)

    def _on_target(self, link: UdpLink, msg, kind: str) -> None:
        """The target aircraft (sysid 2): its stream rates and messages, and no mission."""
        if kind.startswith("COMMAND_"):
            self._reply(link, self.commands[TARGET_SYSID].handle(link.name, msg, self.ticks), TARGET_SYSID)
        else:
            self._reply(link, self.target_missions.handle(msg, link), TARGET_SYSID)

    def _on_heartbeat(self, link, msg) -> None:
        link.counters["heartbeats_in"] += 1

    def _on_system_time(self, link, msg) -> None:
        # A ground station's clock (QGroundControl sends one on connect): the sim clock is ours.
        link.counters["system_time_in"] += 1

    def _on_manual_control(self, link, msg) -> None:
        if self.control.on_manual_control(msg, self.sim_s, link.counters):
            self._broadcast_text(self.d.MAV_SEVERITY_NOTICE, "Failsafe cleared: MANUAL_CONTROL resumed")
            if self.report is not None:
                self.report(f"sim time {self.sim_s:.1f} s: MANUAL_CONTROL resumed: the companion flies the vehicle "
                            f"again ({self.control.flight_mode})")

    def _say_failsafe(self) -> None:
        """The failsafe engaged: one line for a person, whether a companion flew before (it stopped or
        went silent) or none has commanded yet."""
        if self.report is None:
            return
        c, t = self.control, self.sim_s
        if c.accepted:
            self.report(f"sim time {t:.1f} s: no MANUAL_CONTROL for {c.failsafe_timeout_s:g} s after {c.accepted} "
                        "accepted (the companion stopped or its link is lost): the vehicle flies on in the failsafe, "
                        "wings level at trim throttle, until MANUAL_CONTROL resumes")
        else:
            self.report(f"sim time {t:.1f} s: no MANUAL_CONTROL yet: the failsafe flies the vehicle, wings level at "
                        "trim throttle, until a companion commands it")

    def _on_modpilot_module_status(self, link, msg) -> None:
        """The companion reports its modules (our dialect): a new handover starts the target's
        next scripted manoeuvre (the scenario's ``after_handover``), as in the training env."""
        if not self.control.from_sender(msg):
            link.counters["unauthorized_control"] += 1
            return
        for _ in range(self.control.new_handovers(msg)):
            self.world.handover()
        self._forward(link, msg)

    def _forward(self, came_on: UdpLink, msg) -> None:
        """Relay the companion's reports (MODPILOT_MODULE_STATUS, STATUSTEXT) to the other links:
        the ground station sees the mission phase and the handovers without zenoh."""
        self.outbox.forward(came_on, msg, self.sim_s)

    def _on_command(self, link, msg) -> None:
        self._reply(link, self.commands[OWN_SYSID].handle(link.name, msg, self.ticks))

    def _set_mode(self, base_mode: float, custom_mode: float) -> int:
        """A mode request (DO_SET_MODE param1 / param2, SET_MODE): the MAV_RESULT; an accepted new mode
        flies from the next tick (during the failsafe: once MANUAL_CONTROL returns)."""
        result, name = self.modes.request(base_mode, custom_mode)
        if name is None:
            self._broadcast_text(self.d.MAV_SEVERITY_WARNING, f"Mode {custom_mode:g} refused: flies "
                                 f"{', '.join(self.modes.modes)}")
        elif name == AUTO and not self.missions.items:
            self._broadcast_text(self.d.MAV_SEVERITY_WARNING, "Mode auto refused: no plan stored (upload one)")
            return self.d.MAV_RESULT_DENIED
        elif name != self.control.flight_mode:
            self.control.flight_mode = name
            self.missions.progress.set_active(name == AUTO)
            self._broadcast_text(self.d.MAV_SEVERITY_NOTICE, f"Mode {name}")
            self._broadcast_all([self.missions.current_message()])
        return result

    def _mission_start(self, link, msg, now) -> tuple[list, int]:
        """MAV_CMD_MISSION_START (param1: the first item, 0 or out of range: the first of the plan): the plan
        from that item, in AUTO (as ArduPilot switches to AUTO for it)."""
        d = self.d
        if not self.missions.items or AUTO not in self.modes.modes:
            return [], d.MAV_RESULT_DENIED
        first = int(msg.param1) if 0 <= msg.param1 < len(self.missions.items) else 0
        self.missions.set_current(first)
        return [], self._set_mode(*set_mode_params(AUTO))

    def _set_mission_current(self, link, msg, now) -> tuple[list, int]:
        """MAV_CMD_DO_SET_MISSION_CURRENT (param1: seq): as MISSION_SET_CURRENT; DENIED for no item."""
        seq = int(msg.param1) if msg.param1 == msg.param1 else -1
        if not 0 <= seq < len(self.missions.items):
            return [], self.d.MAV_RESULT_DENIED
        self.missions.on_set_current(_SetCurrent(seq, msg), link)
        return [], self.d.MAV_RESULT_ACCEPTED

    def _on_set_mode(self, link, msg) -> None:
        # SET_MODE (deprecated for MAV_CMD_DO_SET_MODE, still sent by older ground stations)
        self._reply(link, [self.modes.set_mode_ack(msg, self._set_mode(msg.base_mode, msg.custom_mode))])

    def _on_mission(self, link, msg) -> None:
        self._reply(link, self.missions.handle(msg, link))

    def _on_request_data_stream(self, link, msg) -> None:
        self.schedule.request_data_stream(link.name, msg.req_stream_id, msg.req_message_rate, bool(msg.start_stop),
                                          self.ticks)

    def _on_param_request_list(self, link, msg) -> None:
        self._reply(link, self.params.on_request_list())

    def _on_param_request_read(self, link, msg) -> None:
        replies = self.params.on_request_read(msg.param_id, msg.param_index)
        if not replies:
            link.counters["unknown_param"] += 1
        self._reply(link, replies)

    def _on_param_set(self, link, msg) -> None:
        replies, accepted = self.params.on_set(msg.param_id, msg.param_value)
        if accepted is None:
            link.counters["unknown_param"] += 1
            return
        if accepted:
            self._params_changed()
        else:
            self._broadcast_text(self.d.MAV_SEVERITY_WARNING,
                                 f"PARAM_SET {param_name(msg.param_id)}={float(msg.param_value):g} refused")
        self._reply(link, replies)  # the protocol's answer: the value now in force

    def _on_file_transfer(self, link, msg) -> None:
        # MAVFTP: no files here; a NAK at once, so that a ground station falls back without retrying
        self._reply(link, ftp_reply(self.d, msg))

    def _on_timesync(self, link, msg) -> None:
        self._reply(link, timesync_reply(self.d, msg, self.sim_s))

    # ------------------------------------------------------------------ status
    def status(self) -> dict:
        return {
            "sim_time_s": self.sim_s, "wall_s": time.perf_counter() - self._started_wall,
            "mode": "lockstep" if self.cfg.lockstep else "realtime", "speed": self.cfg.speed,
            "failsafe": self.control.failsafe, "manual_control": self.control.accepted, "ticks": self.ticks,
            "flight_mode": self.control.flight_mode, "flight_modes": list(self.modes.modes),
            "ports": {link.name: {"bound": link.bound_port, "peer": link.peer[1]} for link in self.links},
            "lag_ms": self.pacer.lag_ms(),
            "load_permille": self._load_permille(),
            "links": {link.name: dict(link.counters) for link in self.links},
            "link": None if self.link_model is None else {**self.link_model.as_dict(), "drawn": self.link_drawn},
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
        if hasattr(self, "pacer"):
            self.write_status()
        if getattr(self, "tlog", None) is not None:
            self.tlog.close()
        for link in self.links:
            link.close()
        self._lock.close()


# stream -> (vehicle, telemetry builder, sim time, own, target, seen) -> (message, sysid): what
# Vehicle._build sends for each stream of DEFAULT_RATES_HZ (a request's answer, or its rate's turn)
_BUILDERS = {
    "HEARTBEAT": lambda v, tb, t, own, tgt, seen: (v._heartbeat(), OWN_SYSID),
    "TARGET_HEARTBEAT": lambda v, tb, t, own, tgt, seen: (tb.heartbeat(v.d.MAV_STATE_ACTIVE, CustomMode.AUTO),
                                                           TARGET_SYSID),
    "TARGET_GLOBAL_POSITION_INT": lambda v, tb, t, own, tgt, seen: (tb.global_position_int(t, tgt), TARGET_SYSID),
    "TARGET_ATTITUDE": lambda v, tb, t, own, tgt, seen: (tb.attitude(t, tgt), TARGET_SYSID),
    "ATTITUDE": lambda v, tb, t, own, tgt, seen: (tb.attitude(t, own), OWN_SYSID),
    "GLOBAL_POSITION_INT": lambda v, tb, t, own, tgt, seen: (tb.global_position_int(t, own), OWN_SYSID),
    "LOCAL_POSITION_NED": lambda v, tb, t, own, tgt, seen: (tb.local_position_ned(t, own), OWN_SYSID),
    "GPS_RAW_INT": lambda v, tb, t, own, tgt, seen: (tb.gps_raw_int(t, own), OWN_SYSID),
    "VFR_HUD": lambda v, tb, t, own, tgt, seen: (tb.vfr_hud(own, v.control.throttle_norm), OWN_SYSID),
    # ADSB_VEHICLE.tslc: seconds since the report the receiver holds was true
    "ADSB_VEHICLE": lambda v, tb, t, own, tgt, seen: (tb.adsb_vehicle(tgt, v.link.target_report_age_s(t) if seen
                                                                      else 0.0), OWN_SYSID),
    "SYS_STATUS": lambda v, tb, t, own, tgt, seen: (tb.sys_status(v._load_permille(), v._drop_rate(), v._errors()),
                                                     OWN_SYSID),
    "SYSTEM_TIME": lambda v, tb, t, own, tgt, seen: (tb.system_time(t), OWN_SYSID),
    "HOME_POSITION": lambda v, tb, t, own, tgt, seen: (tb.home_position(t), OWN_SYSID),
    "MISSION_CURRENT": lambda v, tb, t, own, tgt, seen: (v.missions.current_message(), OWN_SYSID),
}


class _SetCurrent:
    """MAV_CMD_DO_SET_MISSION_CURRENT seen as the MISSION_SET_CURRENT it stands for (its sender's ids kept)."""

    def __init__(self, seq: int, command):
        self.seq, self._command = seq, command

    def get_srcSystem(self) -> int:  # noqa: N802 -- pymavlink's names
        return self._command.get_srcSystem()

    def get_srcComponent(self) -> int:  # noqa: N802
        return self._command.get_srcComponent()
