"""Who flies the own-ship, and how: the companion's MANUAL_CONTROL in the selected flight mode, or
the failsafe when it falls silent.

Only the configured sender (``MC_SYSID`` / ``MC_COMPID``, by default the companion, sysid 1
compid 191) flies the vehicle, with MANUAL_CONTROL ``target`` 1, decoded by
``mavlink_defs.manual_control`` (an axis at INT16_MAX keeps its last value; out-of-range
axes are clamped and counted). The same sender's MODPILOT_MODULE_STATUS.handover_count
starts the target's next scripted manoeuvre. In lockstep each accepted MANUAL_CONTROL is one
control period of sim time to fly; in real time, silence engages the failsafe
(``sitl.failsafe``).

The flight mode (``mavlink_defs.flight_modes``: "manual", the default, or "stabilised") is what
MAV_CMD_DO_SET_MODE / SET_MODE selected among the vehicle's modes. The failsafe is the same in
every mode: it moves the surfaces itself, so the world flies "manual" while it is engaged, and
the selected mode again (its loops started afresh) once MANUAL_CONTROL returns.
"""
from __future__ import annotations

from collections import Counter

from modpilot.mavlink_defs.flight_modes import AUTO, DEFAULT_FLIGHT_MODE, MANUAL, STABILISED
from modpilot.mavlink_defs.identity import OWN_SYSID
from modpilot.mavlink_defs.manual_control import StickCommand, manual_control_to_stick

from .failsafe import failsafe_controls, failsafe_due
from .fdm import Controls, TrimResult
from .state import AircraftState


class ControlInput:
    """The stick in force, the failsafe state, and what the control sender has sent."""

    def __init__(self, trim: TrimResult, sender: tuple[int, int], failsafe_timeout_s: float, lockstep: bool):
        self.trim = trim
        self.sender = sender  # (sysid, compid) allowed to fly: MC_SYSID, MC_COMPID
        self.failsafe_timeout_s = failsafe_timeout_s  # FS_TIMEOUT
        self.lockstep = lockstep
        self.stick = StickCommand(0.0, 0.0, 0.0, trim.throttle_norm)
        self.last_control_s = 0.0
        self.failsafe = False
        self.accepted = 0  # MANUAL_CONTROL accepted
        self.pending_ticks = 0  # lockstep: control periods received, not flown yet
        self.handovers_seen = 0
        self.flight_mode = DEFAULT_FLIGHT_MODE  # selected by MAV_CMD_DO_SET_MODE / SET_MODE

    @property
    def world_mode(self) -> str:
        """The mode the world flies the next tick in: the failsafe's surfaces are flown as they are."""
        if self.failsafe:
            return MANUAL
        return STABILISED if self.flight_mode == AUTO else self.flight_mode  # a plan's items fly through its loops

    def from_sender(self, msg) -> bool:
        return (msg.get_srcSystem(), msg.get_srcComponent()) == self.sender

    def on_manual_control(self, msg, sim_s: float, counters: Counter) -> bool:
        """Take one MANUAL_CONTROL; True when it released the failsafe. Refusals are counted."""
        if msg.target != OWN_SYSID:
            counters["other_sysid"] += 1
            return False
        if not self.from_sender(msg):
            counters["unauthorized_control"] += 1
            return False
        self.stick, clamped = manual_control_to_stick(msg.x, msg.y, msg.z, msg.r, self.stick)
        counters["clamped_axes"] += clamped
        counters["manual_control"] += 1
        self.accepted += 1
        self.last_control_s = sim_s
        if self.lockstep:
            self.pending_ticks += 1
        released, self.failsafe = self.failsafe, False
        return released

    def new_handovers(self, msg) -> int:
        """MODPILOT_MODULE_STATUS (from the sender): how many handovers it reports that are new."""
        new = max(0, msg.handover_count - self.handovers_seen)
        self.handovers_seen += new
        return new

    def engage_if_silent(self, sim_s: float) -> bool:
        """Real time: engage the failsafe after FS_TIMEOUT of silence; True when it engaged now."""
        if self.lockstep or self.failsafe or not failsafe_due(sim_s, self.last_control_s, self.failsafe_timeout_s):
            return False
        self.failsafe = True
        return True

    def controls(self, own: AircraftState) -> Controls:
        """What flies the next tick: the failsafe's hold or the stick in force (by field name)."""
        return failsafe_controls(own, self.trim) if self.failsafe else Controls(**self.stick._asdict())

    @property
    def throttle_norm(self) -> float:
        """The throttle in force (VFR_HUD.throttle)."""
        return self.trim.throttle_norm if self.failsafe else self.stick.throttle_norm
