"""``modpilot companion``: the on-board loop. Connect, wait for telemetry, decide, command, report.

One shape (habit 10): connect the link, wait for the vehicle's and the target's heartbeats
and telemetry, then every agent step (0.2 s of *vehicle* time, read from the telemetry's
``time_boot_ms``) build the observation and let the active module decide. MANUAL_CONTROL
goes out at ``command_hz`` (>= 20 Hz), the latest decision repeated between decisions; in
lockstep exactly one per decision (each one advances the SITL by one agent step).

Watchdogs: own-ship or target telemetry older than ``stale_s`` (wall time) -> stop
commanding (the SITL's failsafe takes over), a ``link_lost`` event, and a clean resume
(``link_regained``) when fresh telemetry returns. Status: zenoh (``companion.status``) at
``status_hz``, the MODPILOT_MODULE_STATUS message at 1 Hz and on every handover, and a
STATUSTEXT on every handover and at the mission's end.
"""
from __future__ import annotations

import json
import math
import signal
import statistics
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from .link import VehicleLink
from .modules import TERMINATION_CODES, ModularPilot, ModuleSpec
from .policy import load_pilot
from .status import StatusPublisher

PHASE_WAITING, PHASE_FLYING, PHASE_SUCCEEDED, PHASE_FAILED, PHASE_LINK_LOST = range(5)
PHASE_NAMES = {PHASE_WAITING: "waiting", PHASE_FLYING: "flying", PHASE_SUCCEEDED: "succeeded",
               PHASE_FAILED: "failed", PHASE_LINK_LOST: "link_lost"}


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


class Companion:
    def __init__(self, cfg: CompanionConfig, specs: list[ModuleSpec], dialect=None):
        if dialect is None:
            from mavlink_defs import modpilot as dialect
        if cfg.command_hz < 20:
            raise ValueError(f"command_hz={cfg.command_hz!r}: MANUAL_CONTROL needs at least 20 Hz")
        self.cfg, self.d = cfg, dialect
        key = Path(cfg.signing_key_file).read_bytes() if cfg.signing_key_file else None
        if key is not None and len(key) != 32:
            raise ValueError(f"signing key {cfg.signing_key_file}: expected 32 bytes, got {len(key)}")
        # a trained actor or a guidance law, by each folder's contract (companion.policy.load_pilot)
        self.policies = [load_pilot(s.path) for s in specs]
        self.pilot = ModularPilot(specs, self.policies)
        self.link = VehicleLink(dialect, cfg.instance, signing_key=key)
        self.status = StatusPublisher(cfg.vehicle, cfg.instance, cfg.zenoh_config) if cfg.zenoh else None
        self.phase = PHASE_WAITING
        self.stick = None
        self.link_lost = False
        self.latencies_s: deque[float] = deque(maxlen=100_000)
        self.inference_s: deque[float] = deque(maxlen=100_000)
        self.events: list[dict] = []
        self._record = open(cfg.record, "w") if cfg.record else None
        self._running = True

    def stop(self, *_args) -> None:
        self._running = False

    # ------------------------------------------------------------------ reporting
    def _event(self, kind: str, **fields) -> None:
        record = {"event": kind, "t_ms": self.link.own.attitude_ms, **fields}
        self.events.append(record)
        if self.status is not None:
            self.status.event(kind, **{k: v for k, v in record.items() if k != "event"})

    def snapshot(self) -> dict:
        g, own = self.pilot.geometry, self.link.own
        lat = sorted(self.latencies_s)
        return {
            "vehicle": self.cfg.vehicle, "phase": PHASE_NAMES[self.phase], "active_module": self.pilot.spec.name,
            "module_index": self.pilot.active, "handovers": self.pilot.handovers,
            "mission": self.pilot.spec.mission.name, "steps": self.pilot.phase_steps,
            "decisions": self.pilot.decisions, "termination": self.pilot.termination,
            "t_ms": own.attitude_ms, "alt_m": own.alt_m if math.isfinite(own.alt_m) else None,
            "D_m": g.distance_m if g else None,
            "AA_deg": math.degrees(g.aspect_angle_rad) if g else None,
            "HCA_deg": math.degrees(g.heading_cross_angle_rad) if g else None,
            "link": {"received": self.link.counters.received, "bad": self.link.counters.bad,
                     "manual_control_sent": self.link.counters.manual_control, "lost": self.link_lost,
                     "own_age_s": _age(own), "target_age_s": _age(self.link.target)},
            "latency_ms": {"median": lat[len(lat) // 2] * 1000 if lat else None,
                           "p99": lat[min(len(lat) - 1, int(0.99 * len(lat)))] * 1000 if lat else None},
            "inference_ms": {"median": statistics.median(self.inference_s) * 1000 if self.inference_s else None},
            "zenoh": {"connected": self.status.connected if self.status else False,
                      "errors": self.status.errors if self.status else 0},
        }

    def _module_status(self) -> None:
        g = self.pilot.geometry
        self.link.send_module_status(max(0, self.link.own.attitude_ms), g.distance_m if g else math.nan,
                                     math.degrees(g.aspect_angle_rad) if g else math.nan,
                                     math.degrees(g.heading_cross_angle_rad) if g else math.nan,
                                     self.pilot.handovers, self.pilot.phase_steps, self.pilot.active, self.phase,
                                     TERMINATION_CODES[self.pilot.termination], self.pilot.spec.name)

    # ------------------------------------------------------------------ the loop
    def run(self) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.stop)
        try:
            if self.status is not None:
                self.status.ensure()
                if self.cfg.zenoh_wait_s > 0:
                    self.status.wait_for_subscribers(self.cfg.zenoh_wait_s)
            self.link.wait_ready(self.cfg.connect_timeout_s)
            self.link.request_streams()  # what we do not read, the vehicle need not send us
            self.phase = PHASE_FLYING
            self._event("started", modules=[s.name for s in self.pilot.specs])
            return self._loop()
        finally:
            if self.status is not None:
                self.status.publish_status(self.snapshot())
                self.status.close()
            self.link.close()
            if self._record is not None:
                self._record.close()

    def _loop(self) -> int:
        step_ms = round(self.pilot.agent_step_s * 1000)
        next_decision_ms = self.link.own.attitude_ms  # decide on the first picture at once
        next_command = next_heartbeat = next_status = next_module_status = time.monotonic()
        ended_at = None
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
            self.link.poll(min(0.05, max(0.0005, min(deadlines) - now)),
                           until=lambda: self._picture_ms() >= next_decision_ms)
            now = time.monotonic()
            own, tgt = self.link.own, self.link.target
            stale = own.age_s(now) > self.cfg.stale_s or tgt.age_s(now) > self.cfg.stale_s
            if stale and not self.link_lost and ended_at is None:
                self.link_lost, self.phase = True, PHASE_LINK_LOST
                self._event("link_lost", own_age_s=_age(own), target_age_s=_age(tgt))
            elif not stale and self.link_lost:
                self.link_lost, self.phase = False, PHASE_FLYING
                self._event("link_regained")
                next_decision_ms = max(next_decision_ms, min(own.attitude_ms, own.position_ms))
            picture_ms = self._picture_ms()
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
                    self.phase = PHASE_SUCCEEDED if self.pilot.termination == "success" else PHASE_FAILED
                    self._module_status()
                    self.link.send_statustext(self.d.MAV_SEVERITY_INFO if self.phase == PHASE_SUCCEEDED
                                              else self.d.MAV_SEVERITY_WARNING,
                                              f"mission {PHASE_NAMES[self.phase]}: {self.pilot.termination}")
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
        stick, events = self.pilot.decide(self.link.own, self.link.target, home[0], home[1])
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
            self._event(kind, **e)
        self.stick = stick


def _age(track) -> float | None:
    age = track.age_s(time.monotonic())
    return round(age, 3) if math.isfinite(age) else None
