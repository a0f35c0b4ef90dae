"""``modpilot companion``: the on-board loop. Connect, wait for telemetry, decide, command, report.

One shape (habit 10): connect the link, wait for the vehicle's and the target's heartbeats
and telemetry, then every agent step (0.2 s of *vehicle* time, read from the telemetry's
``time_boot_ms``) build the observation and let the active module decide. MANUAL_CONTROL
goes out at ``command_hz`` (>= 20 Hz), the latest decision repeated between decisions; in
lockstep exactly one per decision (each one advances the SITL by one agent step).

Flight modes: before a module flies -- the first, and each one a handover gives the commands to
-- the vehicle must fly in the module's contract ``flight_mode`` ("manual" or "stabilised"):
the companion asks for it with MAV_CMD_DO_SET_MODE (``VehicleLink.set_mode``) and waits up to
``mode_timeout_s`` for COMMAND_ACK ACCEPTED. A denial or no answer is :class:`ModeRefused`: that
module does not fly, the companion stops with the reason (and MANUAL_CONTROL stops, so the
vehicle's failsafe holds it). A handover to a module of the same mode sends nothing.

Which vehicle: the first own-ship HEARTBEAT names it (``companion.link``: nobody else is
heard after it). With ``expect_run_id`` its MP_RUN_ID parameter must be that id (a launcher
such as ``modpilot demo`` gives the SITL and the companion the same one), else
:class:`WrongVehicle`. Without modules given, the vehicle's MP_AIRCRAFT parameter picks
them (``graph_for(aircraft)``, the shipped graph of that aircraft).

Watchdogs: own-ship or target telemetry older than ``stale_s`` (wall time; in lockstep at
least ``LOCKSTEP_STALE_S``, the vehicle's answer to our last command) -> stop
commanding (the SITL's failsafe takes over), a ``link_lost`` event, and a clean resume
(``link_regained``) when fresh telemetry returns. In lockstep the vehicle moves only when we
command, so a picture whose sim time has not advanced for ``stall_s`` is a deadlock (the
SITL stopped or gone, our commands lost): :class:`FlightStalled`, a ``stalled`` event and
status, no hanging. Status: zenoh (``companion.status``) at ``status_hz``, the
MODPILOT_MODULE_STATUS message at 1 Hz and on every handover, and a STATUSTEXT on every
handover and at the mission's end.

Errors that end a flight (:class:`CompanionError`, a busy port, no vehicle) are raised with
their reason after the last status is published; ``modpilot companion`` prints it and exits 2.

A person watching (``report``, a callable taking one line; ``modpilot companion`` prints each line
as it comes): the address it waits for the vehicle on, before it waits; the vehicle heard and the
modules it flies; every handover, a lost and a regained link, and the mission's end, success or
failure, each with the vehicle's sim time.
"""
from __future__ import annotations

import json
import math
import signal
import statistics
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

from modpilot.mavlink_defs.identity import AIRCRAFT_PARAM, RUN_ID_PARAM, aircraft_from_code, check_run_id
from modpilot.mavlink_defs.flight_modes import DEFAULT_FLIGHT_MODE
from modpilot.mavlink_defs.modes import Phase, enum_label, termination_code
from modpilot.mavlink_defs.signing import read_signing_key

from .link import NoVehicle, VehicleLink
from .missions import SUCCESS
from .modules import ModularPilot, ModuleSpec
from .plan_client import PlanTransferError, download, move_on, read_waypoints, start, upload
from .plan_pilot import IN_MISSION_MODE, MISSION_STATE_COMPLETE, PlanPilot, load_plan_graph
from .policy import load_pilot
from .status import StatusPublisher

# The mission phase is our dialect's MODPILOT_PHASE (mavlink_defs.modes.Phase): sent as
# MODPILOT_MODULE_STATUS.mission_phase, and by its label ("link_lost") in the zenoh status.
STOPPED = "stopped"  # the zenoh status's phase after a CompanionError (MAVLink: MODPILOT_PHASE_LINK_LOST)


LOCKSTEP_STALE_S = 2.0  # lockstep: telemetry this old after a command is a lost link (< stall_s: 5 s)
AIRCRAFT_READ_S = 2.0  # modules given: wait at most this long for MP_AIRCRAFT, which is only recorded

class CompanionError(RuntimeError):
    """The companion cannot fly on (exit 2); the message is the reason, shown to a person."""


class WrongVehicle(CompanionError):
    """The vehicle heard is not the one this companion was started for (another run id)."""


class FlightStalled(CompanionError):
    """A lockstep flight whose picture stopped advancing: the vehicle and we wait for each other."""


class ModeRefused(CompanionError):
    """The vehicle denied (or did not answer) the flight mode a module's contract needs: it does not fly."""


class NoGraph(CompanionError):
    """No modules were given and none can be chosen for the aircraft the vehicle reports."""


class PlanRefused(CompanionError):
    """The vehicle refused (or did not answer) the plan's upload, download or start."""


class _StopWaiting(Exception):
    """Raised by the signal handler while the companion still waits: leave the wait at once."""


@dataclass
class CompanionConfig:
    vehicle: str = "uav0"  # the name in the zenoh keys
    instance: int = 0  # mavlink_defs.identity.ports(instance): udp companion stream, zenoh listener
    lockstep: bool = False
    command_hz: float = 20.0
    status_hz: float = 2.0
    stale_s: float = 0.5
    connect_timeout_s: float = 30.0
    signing_key_file: str | None = None
    zenoh_config: str | None = None
    zenoh: bool = True
    max_decisions: int | None = None
    linger_s: float = 0.5  # keep reporting this long after the mission ends
    record: str | None = None  # JSON lines, one per decision: observation, action, both aircraft
    zenoh_wait_s: float = 0.0  # before flying, wait this long for an events subscriber (a monitor)
    expect_run_id: int | None = None  # the vehicle's MP_RUN_ID must be this (None: any vehicle)
    param_timeout_s: float = 5.0  # wait this long for a PARAM_VALUE (MP_RUN_ID, MP_AIRCRAFT)
    stall_s: float = 5.0  # lockstep: no new picture for this long (wall time) ends the flight
    mode_timeout_s: float = 3.0  # wait this long for the COMMAND_ACK of a MAV_CMD_DO_SET_MODE
    plan: str | None = None  # a QGC WPL 110 file: uploaded to the vehicle, started, flown (companion.plan_pilot)
    plan_graph: str | None = None  # the plan graph (None: the vehicle's aircraft's, modules/typeN-plan.toml)
    plan_wait_s: float = 1.5  # no modules given: wait this long for MISSION_CURRENT to tell a started plan

    def validate(self) -> None:
        if self.command_hz < 20:
            raise ValueError(f"command_hz={self.command_hz!r}: MANUAL_CONTROL needs at least 20 Hz")
        if self.expect_run_id is not None:
            check_run_id(self.expect_run_id)
        for name in ("stall_s", "param_timeout_s", "stale_s", "mode_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r}: expected > 0 s")


class Companion:
    """``specs``: the modules to fly; None: the graph ``graph_for(aircraft)`` returns for the
    aircraft the vehicle reports (MP_AIRCRAFT), chosen once the vehicle is heard."""

    def __init__(self, cfg: CompanionConfig, specs: list[ModuleSpec] | None, dialect=None, graph_for=None,
                 report: Callable[[str], None] | None = None, plan_graph_for=None):
        if dialect is None:
            from modpilot.mavlink_defs import modpilot as dialect
        cfg.validate()
        if specs is None and graph_for is None:
            raise ValueError("no modules: give specs, or graph_for(aircraft) to choose them by the vehicle's aircraft")
        self.cfg, self.d = cfg, dialect
        self.graph_for, self.plan_graph_for = graph_for, plan_graph_for
        # a plan file is read before anything waits: a bad file is said at once (PlanFileError)
        self.plan_entries = read_waypoints(cfg.plan) if cfg.plan else None
        if cfg.plan_graph:
            load_plan_graph(cfg.plan_graph)  # a bad plan graph, likewise
        self.report = report  # one line for a person, as it happens (None: say nothing)
        key = read_signing_key(cfg.signing_key_file) if cfg.signing_key_file else None
        # the ports first: a stray process holding them is reported before seconds of loading
        self.link = VehicleLink(dialect, cfg.instance, signing_key=key)
        self.status = StatusPublisher(cfg.vehicle, cfg.instance, cfg.zenoh_config) if cfg.zenoh else None
        try:
            if self.status is not None:
                self.status.check_listen_port()
            self.policies, self.pilot = [], None
            if specs is not None:
                self._load(specs)
        except BaseException:
            self.link.close()
            raise
        self.aircraft: str | None = None  # what the vehicle reports, when asked (MP_AIRCRAFT)
        self.reason: str | None = None  # why the companion stopped, after a CompanionError
        self.mission_phase = Phase.WAITING
        self.stick = None
        self.link_lost = False
        self.flight_mode: str | None = None  # the mode the vehicle acknowledged last (None: not asked yet)
        self.latencies_s: deque[float] = deque(maxlen=100_000)
        self.inference_s: deque[float] = deque(maxlen=100_000)
        self.events: list[dict] = []
        self._record = open(cfg.record, "w") if cfg.record else None
        self._running = True
        self._waiting = False  # in run()'s waits, before the flight: a signal ends the wait at once

    def stop(self, *_args) -> None:
        """SIGINT / SIGTERM: flying, end after this loop turn; still waiting (for a subscriber, the
        vehicle, a parameter), stop waiting now."""
        self._running = False
        if self._waiting:
            self._waiting = False
            raise _StopWaiting

    def _load(self, specs: list[ModuleSpec], aircraft: str | None = None) -> None:
        # a trained actor or a guidance law, by each folder's contract (companion.policy.load_pilot)
        self.policies = [load_pilot(s.path, aircraft=aircraft) for s in specs]
        self.pilot = ModularPilot(specs, self.policies)

    # ------------------------------------------------------------------ reporting
    def _say(self, text: str) -> None:
        if self.report is not None:
            self.report(text)

    def _sim_time(self) -> str:
        return f"t={max(0, self.link.own.attitude_ms) / 1000:.1f} s"

    def _event(self, kind: str, **fields) -> None:
        record = {"event": kind, "t_ms": self.link.own.attitude_ms, **fields}
        self.events.append(record)
        if self.status is not None:
            self.status.event(kind, **{k: v for k, v in record.items() if k != "event"})

    def snapshot(self) -> dict:
        pilot, own = self.pilot, self.link.own
        g = pilot.geometry if pilot else None
        lat = sorted(self.latencies_s)
        return {
            "vehicle": self.cfg.vehicle, "phase": STOPPED if self.reason else self.mission_phase.label,
            "reason": self.reason, "aircraft": self.aircraft,
            "active_module": pilot.spec.name if pilot else None, "module_index": pilot.active if pilot else None,
            "handovers": pilot.handovers if pilot else 0, "mission": pilot.spec.mission.name if pilot else None,
            "steps": pilot.phase_steps if pilot else 0, "decisions": pilot.decisions if pilot else 0,
            "termination": pilot.termination if pilot else None, "flight_mode": self.flight_mode,
            **({"item": pilot.item[0], "item_kind": pilot.item[1], "items": len(pilot.entries)}
               if isinstance(pilot, PlanPilot) else {}),
            "t_ms": own.attitude_ms, "alt_m": own.alt_m if math.isfinite(own.alt_m) else None,
            "D_m": g.distance_m if g else None,
            "AA_deg": math.degrees(g.aspect_angle_rad) if g else None,
            "HCA_deg": math.degrees(g.heading_cross_angle_rad) if g else None,
            "link": {"received": self.link.counters.received, "bad": self.link.counters.bad,
                     "foreign": self.link.counters.foreign, "manual_control_sent": self.link.counters.manual_control, "lost": self.link_lost,
                     "own_age_s": _age(own), "target_age_s": _age(self.link.target)},
            # milliseconds to the microsecond: what a clock of this kind can tell
            "latency_ms": {"median": round(lat[len(lat) // 2] * 1000, 3) if lat else None,
                           "p99": round(lat[min(len(lat) - 1, int(0.99 * len(lat)))] * 1000, 3) if lat else None},
            "inference_ms": {"median": round(statistics.median(self.inference_s) * 1000, 3)
                             if self.inference_s else None},
            "zenoh": {"connected": self.status.connected if self.status else False,
                      "errors": self.status.errors if self.status else 0},
        }

    def _module_status(self) -> None:
        g = self.pilot.geometry
        self.link.send_module_status(max(0, self.link.own.attitude_ms), g.distance_m if g else math.nan,
                                     math.degrees(g.aspect_angle_rad) if g else math.nan,
                                     math.degrees(g.heading_cross_angle_rad) if g else math.nan,
                                     self.pilot.handovers, self.pilot.phase_steps, self.pilot.active,
                                     self.mission_phase, termination_code(self.pilot.termination), self.pilot.spec.name)

    # ------------------------------------------------------------------ the loop
    def run(self) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.stop)
        self._waiting = True
        try:
            if self.status is not None:
                self.status.ensure()
                if self.cfg.zenoh_wait_s > 0:
                    self.status.wait_for_subscribers(self.cfg.zenoh_wait_s)
            connect_deadline = time.monotonic() + self.cfg.connect_timeout_s
            self._say(f"waiting for the vehicle on udp {self.link.host}:{self.link.port}…")
            host, port = self.link.wait_vehicle(self.cfg.connect_timeout_s)
            self._check_run_id()
            flies_plan = self.plan_entries is not None or (self.pilot is None and self._plan_started())
            if self.pilot is None and not flies_plan:
                self._choose_graph()
            else:
                self._read_aircraft()
            self.link.wait_ready(max(1.0, connect_deadline - time.monotonic()))
            if flies_plan:
                self._load_plan()
            self._waiting = False
            self.link.request_streams()  # what we do not read, the vehicle need not send us
            self._fly_in_module_mode(report=False)  # before the first module flies: "started" says it
            self.mission_phase = Phase.FLYING
            self._event("started", modules=[s.name for s in self.pilot.specs], flight_mode=self.flight_mode,
                        **({"items": [e.kind for e in self.pilot.entries]} if self._plan else {}))
            aircraft = f" ({self.aircraft})" if self.aircraft else ""
            flown = (f"its plan of {len(self.pilot.entries)} items ({', '.join(e.kind for e in self.pilot.entries)})"
                     if self._plan else " -> ".join(f"{s.name} ({s.mission.name})" for s in self.pilot.specs))
            self._say(f"vehicle at udp {host}:{port}{aircraft}, {self._sim_time()}: flying {flown} in the "
                      f"{self.flight_mode} mode")
            return self._loop()
        except _StopWaiting:
            return 1  # stopped before the flight began: no mission flown
        except (CompanionError, NoVehicle) as exc:
            self._waiting = False
            self.reason = str(exc)
            self.mission_phase = Phase.LINK_LOST if isinstance(exc, FlightStalled) else self.mission_phase
            self._event("stalled" if isinstance(exc, FlightStalled) else "no_vehicle" if isinstance(exc, NoVehicle)
                        else "refused", reason=self.reason)
            if self.link.vehicle_addr is not None:
                self.link.send_statustext(self.d.MAV_SEVERITY_CRITICAL, f"companion stopped: {self.reason}")
            raise
        finally:
            self._waiting = False
            if self.status is not None:
                self.status.publish_status(self.snapshot())
                self.status.close()
            self.link.close()
            if self._record is not None:
                self._record.close()

    def _check_run_id(self) -> None:
        """The vehicle must be the one we were started for: its MP_RUN_ID is our expected run id."""
        expected = self.cfg.expect_run_id
        if expected is None:
            return
        host, port = self.link.vehicle_addr
        try:
            value = self.link.read_param(RUN_ID_PARAM, self.cfg.param_timeout_s)
        except NoVehicle as exc:
            raise WrongVehicle(f"{exc}; expected {RUN_ID_PARAM} = {expected}: this is not the vehicle this "
                               "companion was started for") from None
        if value != expected:
            raise WrongVehicle(f"the vehicle at udp {host}:{port} reports {RUN_ID_PARAM} = {value:g}, expected "
                               f"{expected}: another SITL sends to udp port {self.link.port} (a stray `modpilot sitl "
                               f"--instance {self.cfg.instance}`?); stop it and start again")

    def _read_aircraft(self) -> None:
        """Modules given: the aircraft the vehicle reports (MP_AIRCRAFT) is only recorded (the status's
        ``aircraft``); a vehicle without the parameter (not a modpilot SITL) flies all the same."""
        try:
            self.aircraft = aircraft_from_code(self.link.read_param(AIRCRAFT_PARAM, min(self.cfg.param_timeout_s,
                                                                                        AIRCRAFT_READ_S)))
        except NoVehicle:
            self.aircraft = None

    @property
    def _plan(self) -> bool:
        return isinstance(self.pilot, PlanPilot)

    def _plan_started(self) -> bool:
        """No modules given: does the vehicle fly a started plan (MISSION_CURRENT: mission_mode 1, AUTO)?"""
        deadline = time.monotonic() + self.cfg.plan_wait_s
        while self.link.mission_current is None and time.monotonic() < deadline:
            self.link.poll(0.05)
        current = self.link.mission_current
        return current is not None and current[3] == IN_MISSION_MODE and current[2] != MISSION_STATE_COMPLETE

    def _load_plan(self) -> None:
        """The plan to fly: ``--plan``'s file uploaded and started, then the vehicle's own copy downloaded (what
        it judges is what is flown), with the plan graph of its aircraft."""
        try:
            if self.plan_entries is not None:
                upload(self.link, self.plan_entries)
                result = start(self.link, self.cfg.mode_timeout_s)
                if result != self.d.MAV_RESULT_ACCEPTED:
                    answer = "no answer" if result is None else enum_label(self.d, "MAV_RESULT", result).upper()
                    raise PlanRefused(f"the vehicle answered MAV_CMD_MISSION_START with {answer} (expected ACCEPTED)")
                self._say(f"plan {self.cfg.plan} uploaded ({len(self.plan_entries)} items) and started")
            entries = download(self.link)
        except PlanTransferError as exc:
            raise PlanRefused(str(exc)) from None
        path = self.cfg.plan_graph
        if path is None:
            if self.plan_graph_for is None or self.aircraft is None:
                raise NoGraph("the vehicle flies a plan and no plan graph is given (--plan-graph) or known for "
                              f"its aircraft ({self.aircraft or 'not reported'})")
            path = self.plan_graph_for(self.aircraft)
        home = self._home()
        self.pilot = PlanPilot(load_plan_graph(path), entries, home, aircraft=self.aircraft)
        self.policies = self.pilot.policies

    def _home(self) -> tuple[float, float, float]:
        """HOME_POSITION (asked for once if not heard yet), else where the own-ship is."""
        if self.link.home is None:
            self.link.request_message(self.d.MAVLINK_MSG_ID_HOME_POSITION)
            deadline = time.monotonic() + self.cfg.param_timeout_s
            while self.link.home is None and time.monotonic() < deadline:
                self.link.poll(0.05)
        own = self.link.own
        return tuple(self.link.home) if self.link.home is not None else (own.lat_deg, own.lon_deg, own.alt_m)

    def _choose_graph(self) -> None:
        """No modules given: fly the graph of the aircraft the vehicle says it flies (MP_AIRCRAFT)."""
        try:
            code = self.link.read_param(AIRCRAFT_PARAM, self.cfg.param_timeout_s)
        except NoVehicle as exc:
            raise NoGraph(f"{exc}; without {AIRCRAFT_PARAM} the companion cannot choose modules: pass --graph "
                          "or --module") from None
        self.aircraft = aircraft_from_code(code)
        try:
            specs = self.graph_for(self.aircraft)
        except (ValueError, OSError) as exc:
            raise NoGraph(f"the vehicle reports {AIRCRAFT_PARAM} = {code:g}"
                          f"{f' ({self.aircraft})' if self.aircraft else ''}: {exc}") from None
        self._load(specs, aircraft=self.aircraft)

    def _loop(self) -> int:
        step_ms = round(self.pilot.agent_step_s * 1000)
        next_decision_ms = self.link.own.attitude_ms  # decide on the first picture at once
        next_command = next_heartbeat = next_status = next_module_status = time.monotonic()
        ended_at = None
        progress_ms, progress_wall = self._picture_ms(), time.monotonic()  # the stall watchdog's last advance
        home = self.link.home or (self.link.own.lat_deg, self.link.own.lon_deg, self.link.own.alt_m)
        while self._running:
            now = time.monotonic()
            deadlines = [next_heartbeat, next_module_status]
            if self.status is not None:
                deadlines.append(next_status)
            if not self.cfg.lockstep and self.stick is not None and ended_at is None:
                deadlines.append(next_command)
            # Sleep in select() until telemetry arrives or the next deadline, never spin; stop
            # reading as soon as the picture of the next decision is complete.
            # (while the link is lost, read for the whole timeout: the picture that ends the loss
            # must be read even when its sim time is not beyond the one we hold)
            self.link.poll(min(0.05, max(0.0005, min(deadlines) - now)),
                           until=lambda: not self.link_lost and self._picture_ms() >= next_decision_ms)
            now = time.monotonic()
            own, tgt = self.link.own, self.link.target
            # in lockstep the vehicle sends nothing new until our first command: a picture that
            # waited for us (modules loading) is not a lost link
            waiting_for_us = self.cfg.lockstep and self.pilot.decisions == 0
            # in lockstep the vehicle answers each command: a slow answer (a busy machine) is
            # not a lost link before LOCKSTEP_STALE_S; a vehicle that stopped is the stall watchdog's
            stale_s = max(self.cfg.stale_s, LOCKSTEP_STALE_S) if self.cfg.lockstep else self.cfg.stale_s
            stale = not waiting_for_us and (own.age_s(now) > stale_s or tgt.age_s(now) > stale_s)
            if stale and not self.link_lost and ended_at is None:
                self.link_lost, self.mission_phase = True, Phase.LINK_LOST
                self._event("link_lost", own_age_s=_age(own), target_age_s=_age(tgt))
                self._say(f"link lost at {self._sim_time()}: telemetry older than {stale_s:g} s, no commands sent "
                          "(the vehicle's failsafe flies it)")
            elif not stale and self.link_lost:
                self.link_lost, self.mission_phase = False, Phase.FLYING
                self._event("link_regained")
                self._say(f"link regained at {self._sim_time()}: {self.pilot.spec.name} flies on")
                next_decision_ms = max(next_decision_ms, min(own.attitude_ms, own.position_ms))
            picture_ms = self._picture_ms()
            if picture_ms > progress_ms:
                progress_ms, progress_wall = picture_ms, now
            elif self.cfg.lockstep and ended_at is None and now - progress_wall > self.cfg.stall_s:
                raise FlightStalled(
                    f"lockstep flight stalled: no new telemetry for {now - progress_wall:.1f} s at sim time "
                    f"{max(progress_ms, 0) / 1000:.1f} s, after {self.pilot.decisions} decisions (the vehicle waits "
                    f"for MANUAL_CONTROL, the companion for its telemetry: is the SITL stopped or gone?)")
            if ended_at is None and not self.link_lost and picture_ms >= next_decision_ms:
                received = max(own.attitude_wall, own.position_wall, tgt.attitude_wall, tgt.position_wall)
                self._decide(home)
                next_decision_ms = picture_ms + step_ms if not self.cfg.lockstep else next_decision_ms + step_ms
                if self.stick is not None:
                    self.link.send_manual_control(self.stick)
                    self.latencies_s.append(time.monotonic() - received)
                    next_command = time.monotonic() + 1.0 / self.cfg.command_hz
                if self.pilot.done:
                    ended_at = time.monotonic()
                    self.mission_phase = Phase.SUCCEEDED if self.pilot.termination == SUCCESS else Phase.FAILED
                    self._module_status()
                    self.link.send_statustext(self.d.MAV_SEVERITY_INFO if self.mission_phase == Phase.SUCCEEDED
                                              else self.d.MAV_SEVERITY_WARNING,
                                              f"mission {self.mission_phase.label}: {self.pilot.termination}")
                    self._say(f"mission {self.mission_phase.label} ({self.pilot.termination}) at {self._sim_time()}: "
                              f"{self.pilot.spec.name} ({self.pilot.spec.mission.name}) after "
                              f"{self.pilot.phase_steps} steps, {self.pilot.decisions} decisions in all")
                if self.cfg.max_decisions is not None and self.pilot.decisions >= self.cfg.max_decisions:
                    ended_at = ended_at or time.monotonic()
            now = time.monotonic()
            if (not self.cfg.lockstep and now >= next_command and self.stick is not None and not self.link_lost
                    and ended_at is None):
                self.link.send_manual_control(self.stick)  # the latest decision, repeated
                next_command = now + 1.0 / self.cfg.command_hz
            if now >= next_heartbeat:
                self.link.send_heartbeat(self.d.MAV_STATE_ACTIVE)
                next_heartbeat = now + 1.0
            if now >= next_module_status:
                self._module_status()
                next_module_status = now + 1.0
            if now >= next_status and self.status is not None:
                self.status.publish_status(self.snapshot())
                next_status = now + 1.0 / self.cfg.status_hz
            if ended_at is not None and now - ended_at >= self.cfg.linger_s:
                break
        return 0 if self.pilot.termination == "success" else 1

    def _picture_ms(self) -> int:
        own, tgt = self.link.own, self.link.target
        return min(own.attitude_ms, own.position_ms, tgt.attitude_ms, tgt.position_ms)

    def _decide(self, home) -> None:
        module = self.pilot.active
        early = self.pilot.update(self.link.mission_current, self.link.reached) if self._plan else []
        stick, events = self.pilot.decide(self.link.own, self.link.target, home[0], home[1])
        events = early + events
        if self._record is not None:
            own, tgt = self.link.own, self.link.target
            self._record.write(json.dumps({
                "t_ms": own.attitude_ms, "module": module, "state": self.pilot.last_state.tolist(),
                "stick": list(stick) if stick is not None else None,
                "own": [own.lat_deg, own.lon_deg, own.alt_m], "target": [tgt.lat_deg, tgt.lon_deg, tgt.alt_m],
                "events": [e["event"] for e in events]}) + "\n")
        policy = self.policies[self.pilot.active]
        if math.isfinite(policy.last_inference_s):
            self.inference_s.append(policy.last_inference_s)
        for e in events:
            kind = e.pop("event")
            if kind == "handover":  # the SITL starts the target's next manoeuvre on this report
                self._module_status()
                self.link.send_statustext(self.d.MAV_SEVERITY_INFO, f"handover {e['from']} -> {e['to']}")
                after = f" (after {e['steps']} steps)" if "steps" in e else ""
                self._say(f"handover {e['from']} -> {e['to']} at {self._sim_time()}{after}")
            elif kind in ("follow_done", "item_failed"):  # the plan moves on: the follow held, or failed
                move_on(self.link, e["move_to"])
                self._say(f"item {e['seq']} (follow) {'held' if kind == 'follow_done' else 'failed'} "
                          f"({e['termination']}) at {self._sim_time()}: the plan moves on to item {e['move_to']}")
            elif kind == "item":
                self._module_status()
                self.link.send_statustext(self.d.MAV_SEVERITY_INFO, f"item {e['seq']} {e['item_kind']}: {e['module']}")
                self._say(f"item {e['seq']} ({e['item_kind']}) at {self._sim_time()}: {e['module']} flies")
            elif kind == "reached":
                self._say(f"item {e['seq']} ({e['item_kind']}) reached at {self._sim_time()}")
            self._event(kind, **e)
        if stick is not None:
            self._fly_in_module_mode()  # a handover to a module of another mode: before its first command
        self.stick = stick

    def _fly_in_module_mode(self, report: bool = True) -> None:
        """Set the vehicle to the active module's flight mode (nothing to send when it flies in it already);
        ``report``: a ``flight_mode`` event when it changed."""
        mode = self.pilot.flight_mode or DEFAULT_FLIGHT_MODE
        if mode == self.flight_mode:
            return
        module, timeout_s = self.pilot.spec.name, self.cfg.mode_timeout_s
        result = self.link.set_mode(mode, timeout_s)
        if result != self.d.MAV_RESULT_ACCEPTED:
            answer = (f"did not answer MAV_CMD_DO_SET_MODE within {timeout_s:g} s" if result is None else
                      f"answered MAV_CMD_DO_SET_MODE with {enum_label(self.d, 'MAV_RESULT', result).upper()}")
            raise ModeRefused(f"module {module} flies in the {mode} mode and the vehicle {answer} (expected "
                              f"ACCEPTED): not flying it; the vehicle's failsafe holds it")
        self.flight_mode = mode
        if report:
            self._event("flight_mode", module=module, mode=mode)


def _age(track) -> float | None:
    age = track.age_s(time.monotonic())
    return round(age, 3) if math.isfinite(age) else None
