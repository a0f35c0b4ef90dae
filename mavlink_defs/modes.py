"""The numbers of our dialect's enums as Python enums: HEARTBEAT custom modes, mission phases, terminations.

``modpilot.xml`` defines MODPILOT_CUSTOM_MODE, MODPILOT_PHASE and MODPILOT_TERMINATION; the
enums here are built from the generated dialect's tables, so no side restates a number:

* :class:`CustomMode` -- HEARTBEAT.custom_mode: COMPANION (the companion's MANUAL_CONTROL flies
  the own-ship), FAILSAFE (the SITL's failsafe flies it), TARGET (the target's HEARTBEAT: it
  flies its script). ``NO_CUSTOM_MODE`` is the custom_mode of a HEARTBEAT from something that
  is no autopilot (MAV_AUTOPILOT_INVALID: the companion, a ground station), which MAVLink ignores.
* :class:`Phase` -- MODPILOT_MODULE_STATUS.mission_phase: WAITING, FLYING, SUCCEEDED, FAILED, LINK_LOST.
* :class:`Termination` -- MODPILOT_MODULE_STATUS.last_termination: NONE, SUCCESS, CRASH,
  OVERTAKE, TIMEOUT, NEAR_MISS; :func:`termination_code` maps ``companion.missions``' reasons
  ("success", "near_miss", ..., None while flying) to it by name.

Each member's ``label`` is its name in lower case ("link_lost"), as the zenoh status and the
monitor show it.
"""
from __future__ import annotations

from enum import IntEnum

from . import modpilot as _dialect

NO_CUSTOM_MODE = 0  # HEARTBEAT.custom_mode of a component with MAV_AUTOPILOT_INVALID: unused


class _DialectEnum(IntEnum):
    @property
    def label(self) -> str:
        return self.name.lower()


def _from_dialect(cls_name: str, enum_name: str):
    prefix = enum_name + "_"
    members = {entry.name.removeprefix(prefix): value for value, entry in _dialect.enums[enum_name].items()
               if not entry.name.endswith("_ENUM_END")}
    return _DialectEnum(cls_name, members, module=__name__)


CustomMode = _from_dialect("CustomMode", "MODPILOT_CUSTOM_MODE")
Phase = _from_dialect("Phase", "MODPILOT_PHASE")
Termination = _from_dialect("Termination", "MODPILOT_TERMINATION")


def termination_code(reason: str | None) -> Termination:
    """The MODPILOT_TERMINATION of a mission's end reason (``companion.missions``: "success", ...;
    None while the mission flies)."""
    if reason is None:
        return Termination.NONE
    try:
        return Termination[reason.upper()]
    except KeyError:
        raise ValueError(f"termination {reason!r}: expected None or one of "
                         f"{', '.join(t.label for t in Termination if t is not Termination.NONE)}") from None


def enum_label(dialect, enum_name: str, value: int) -> str:
    """The lower-case name of ``value`` in the dialect's enum ``enum_name`` ("link_lost"), or the
    number as text when the dialect has no such entry (a newer sender)."""
    entry = dialect.enums.get(enum_name, {}).get(value)
    return entry.name.removeprefix(f"{enum_name}_").lower() if entry is not None else str(value)
