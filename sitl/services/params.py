"""The parameter protocol of the SITL autopilot (PARAM_REQUEST_LIST / _READ / PARAM_SET).

Every parameter is a REAL32 (MAV_PARAM_TYPE_REAL32) listed in name order, so its
``param_index`` is its place in that order. Writable parameters carry a check of the new
value; read-only ones (what the vehicle says about itself: SIM_*, ``MP_AIRCRAFT``,
``MP_RUN_ID``) refuse every PARAM_SET. The protocol's answer to PARAM_SET is always the
PARAM_VALUE now in force, so a refused set shows the unchanged value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from modpilot.mavlink_defs.identity import AIRCRAFT_PARAM, RUN_ID_PARAM, aircraft_code


@dataclass
class Parameter:
    value: float
    check: Callable[[float], bool] | None = None  # None: read-only
    doc: str = ""


def _positive(v: float) -> bool:
    return v > 0


def _id_byte(v: float) -> bool:  # a MAVLink sysid / compid
    return v == int(v) and 0 <= v <= 255


def vehicle_parameters(*, failsafe_timeout_s: float, control_sysid: int, control_compid: int, speed: float,
                       seed: int, aircraft: str, run_id: int | None) -> dict[str, Parameter]:
    """The SITL's parameter table."""
    return {
        "FS_TIMEOUT": Parameter(failsafe_timeout_s, _positive, "sim seconds without MANUAL_CONTROL before failsafe"),
        "MC_SYSID": Parameter(float(control_sysid), _id_byte, "sysid whose MANUAL_CONTROL flies the vehicle"),
        "MC_COMPID": Parameter(float(control_compid), _id_byte, "compid whose MANUAL_CONTROL flies the vehicle"),
        "SIM_SPEED": Parameter(speed, None, "x real time (lockstep: as given, unused)"),
        "SIM_SEED": Parameter(float(seed), None, "the world's seed"),
        AIRCRAFT_PARAM: Parameter(aircraft_code(aircraft), None, "mavlink_defs.identity.AIRCRAFT_CODES"),
        RUN_ID_PARAM: Parameter(float(run_id or 0), None, "the run id the SITL was started with (0: none)"),
    }


def param_name(param_id) -> str:
    """PARAM_*.param_id as text: up to 16 chars, NUL-padded (pymavlink gives str or bytes)."""
    name = param_id if isinstance(param_id, str) else param_id.decode(errors="replace")
    return name.rstrip("\x00")


class ParameterService:
    """Answers the parameter protocol from one table; ``values`` is the live view."""

    def __init__(self, dialect, table: dict[str, Parameter]):
        self.d = dialect
        self.table = table
        self.names = sorted(table)
        self.index = {name: i for i, name in enumerate(self.names)}
        self.values = {name: p.value for name, p in table.items()}

    def value_message(self, name: str):
        """PARAM_VALUE of ``name``: its value, REAL32, the list's length and its index."""
        return self.d.MAVLink_param_value_message(name.encode(), self.values[name], self.d.MAV_PARAM_TYPE_REAL32,
                                                  len(self.names), self.index[name])

    def on_request_list(self) -> list:
        """PARAM_REQUEST_LIST: every parameter, in index order."""
        return [self.value_message(name) for name in self.names]

    def on_request_read(self, param_id, param_index: int) -> list:
        """PARAM_REQUEST_READ: by ``param_index`` when it is >= 0 (the spec), else by name.
        Nothing for an unknown one (empty list)."""
        name = self.names[param_index] if 0 <= param_index < len(self.names) else param_name(param_id)
        return [self.value_message(name)] if name in self.values else []

    def on_set(self, param_id, value: float) -> tuple[list, bool | None]:
        """PARAM_SET: (the PARAM_VALUE now in force, accepted?); ([], None) for an unknown name."""
        name = param_name(param_id)
        if name not in self.table:
            return [], None
        check = self.table[name].check
        value = float(value)
        accepted = check is not None and math.isfinite(value) and check(value)
        if accepted:
            self.values[name] = value
        return [self.value_message(name)], accepted
