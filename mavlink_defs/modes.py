"""The numbers of our dialect's enums as Python enums: HEARTBEAT custom modes, mission phases, terminations.

``modpilot.xml`` defines MODPILOT_CUSTOM_MODE, MODPILOT_PHASE and MODPILOT_TERMINATION; the
enums here are built from the generated dialect's tables, so no side restates a number:

* :class:`CustomMode` -- HEARTBEAT.custom_mode: MANUAL (the companion's MANUAL_CONTROL moves the
  surfaces), STABILISED (it gives roll / pitch targets to the vehicle's inner loops), FAILSAFE
  (the SITL's failsafe flies it), AUTO (an onboard plan: the own-ship's uploaded mission, flown by
  the companion item by item; the target's script). The
  numbers are ArduPlane's nearest modes (0 MANUAL, 5 FBWA, 2 STABILIZE, 10 AUTO), so MAVProxy
  shows true names. ``NO_CUSTOM_MODE`` is the custom_mode of a HEARTBEAT from something that
  is no autopilot (MAV_AUTOPILOT_INVALID: the companion, a ground station), which MAVLink ignores.
* :data:`FLIGHT_MODES` -- the modes a pilot can select (``mavlink_defs.flight_modes``: "manual",
  "stabilised") -> their CustomMode; :data:`VEHICLE_MODES` adds "auto"; the one encoding of a mode request,
  :func:`set_mode_params` (MAV_CMD_DO_SET_MODE param1 / param2, SET_MODE base_mode /
  custom_mode), beside its decoder :func:`requested_mode`.
* :class:`Phase` -- MODPILOT_MODULE_STATUS.mission_phase: WAITING, FLYING, SUCCEEDED, FAILED, LINK_LOST.
* :class:`Termination` -- MODPILOT_MODULE_STATUS.last_termination: NONE, SUCCESS, CRASH,
  OVERTAKE, TIMEOUT, NEAR_MISS; :func:`termination_code` maps ``companion.missions``' reasons
  ("success", "near_miss", ..., None while flying) to it by name.

Each member's ``label`` is its name in lower case ("link_lost"), as the zenoh status and the
monitor show it.
"""
from __future__ import annotations

import math
from enum import IntEnum

from . import modpilot as _dialect
from .flight_modes import AUTO, FLIGHT_MODE_NAMES, check_flight_mode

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


# The selectable flight modes (mavlink_defs.flight_modes: the names) and their HEARTBEAT numbers;
# FAILSAFE and TARGET are states, not modes a pilot may ask for.
FLIGHT_MODES: dict[str, CustomMode] = {name: CustomMode[name.upper()] for name in FLIGHT_MODE_NAMES}


def flight_mode(name: str) -> CustomMode:
    """The HEARTBEAT custom_mode of flight mode ``name`` ("manual", "stabilised"); UnknownFlightMode
    (with a did-you-mean) otherwise."""
    return FLIGHT_MODES[check_flight_mode(name)]


VEHICLE_MODES: dict[str, CustomMode] = {**FLIGHT_MODES, AUTO: CustomMode.AUTO}


def vehicle_mode(name: str) -> CustomMode:
    """The HEARTBEAT custom_mode of a vehicle mode: a flight mode (``flight_mode``) or "auto"."""
    return CustomMode.AUTO if name == AUTO else flight_mode(name)


def set_mode_params(name: str) -> tuple[int, int]:
    """(base_mode, custom_mode) asking for vehicle mode ``name`` ("manual", "stabilised", "auto"):
    MAV_CMD_DO_SET_MODE's param1 / param2 and SET_MODE's base_mode / custom_mode. Our modes are custom
    modes: MAV_MODE_FLAG_CUSTOM_MODE_ENABLED."""
    return _dialect.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(vehicle_mode(name))


def requested_mode(base_mode: float, custom_mode: float) -> str | None:
    """The flight mode a mode request asks for (DO_SET_MODE param1 / param2 arrive as floats), or
    None when it asks for none of ours: no MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in ``base_mode`` (a
    standard MAV_MODE we do not fly), or a custom_mode that is not a selectable mode (``VEHICLE_MODES``)."""
    if not (math.isfinite(base_mode) and math.isfinite(custom_mode)):
        return None
    if not int(base_mode) & _dialect.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or custom_mode != int(custom_mode):
        return None
    return next((name for name, mode in VEHICLE_MODES.items() if mode == int(custom_mode)), None)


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
