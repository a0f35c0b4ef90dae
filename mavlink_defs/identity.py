"""Who is who on the wire, and which port each role of each instance uses: the one place.

Identity (PX4-like): the own-ship autopilot is sysid 1 compid 1, the target it simulates
sysid 2 compid 1, the companion sysid 1 compid 191 (MAV_COMP_ID_ONBOARD_COMPUTER-like),
a ground station sysid 255 compid 190 (MAV_COMP_ID_MISSIONPLANNER).

Ports of instance N (0..99), on loopback by default: the ground-station stream
``14550 + 20 N``, the companion stream ``14540 + 20 N``, the companion's zenoh listener
``7447 + 20 N``. A stride of 20 with bases 10 apart means no port of any role of any
instance equals another's (the first rule, +10 N for all, put instance 1's companion
stream on instance 0's ground-station port); ``tests/mavlink_defs/test_identity.py``
enumerates all 300.
"""
from __future__ import annotations

from typing import NamedTuple

OWN_SYSID = 1
AUTOPILOT_COMPID = 1
TARGET_SYSID = 2
TARGET_COMPID = 1
COMPANION_COMPID = 191
GCS_SYSID = 255
GCS_COMPID = 190
BROADCAST = 0  # target_system / target_component 0: every system / every component (common.xml)

INSTANCES = range(100)
PORT_STRIDE = 20
GCS_PORT_BASE = 14550
COMPANION_PORT_BASE = 14540
ZENOH_PORT_BASE = 7447


class InstanceError(ValueError):
    """An instance number outside 0..99."""


class Ports(NamedTuple):
    gcs: int  # udp: the SITL's ground-station stream goes here (MAVProxy, QGroundControl, modpilot monitor)
    companion: int  # udp: the SITL's companion stream goes here; the companion listens on it
    zenoh: int  # tcp: the companion's zenoh session listens here


def ports(instance: int) -> Ports:
    """The ports of SITL / companion instance ``instance`` (0..99)."""
    if isinstance(instance, bool) or not isinstance(instance, int) or instance not in INSTANCES:
        raise InstanceError(f"instance {instance!r}: expected a whole number 0..99 (ports {GCS_PORT_BASE} + "
                            f"{PORT_STRIDE} x instance)")
    shift = PORT_STRIDE * instance
    return Ports(GCS_PORT_BASE + shift, COMPANION_PORT_BASE + shift, ZENOH_PORT_BASE + shift)


# ---------------------------------------------------------------- what the vehicle says about itself
# Read-only parameters of the SITL (PARAM_VALUE, MAV_PARAM_TYPE_REAL32), so that any ground
# station or companion can ask with the standard parameter protocol:
#   MP_AIRCRAFT  which aircraft the vehicle flies (AIRCRAFT_CODES; 0 = one we have no code for)
#   MP_RUN_ID    the run id the vehicle was started with (0 = none): a launcher such as
#                `modpilot demo` starts the SITL and the companion with the same id and the
#                companion refuses a vehicle that reports another one (a stray SITL).
AIRCRAFT_PARAM = "MP_AIRCRAFT"
RUN_ID_PARAM = "MP_RUN_ID"
AIRCRAFT_CODES = {"uav_type1": 1.0, "uav_type2": 2.0}
RUN_ID_MAX = 2**24 - 1  # every whole number up to here is exact in a REAL32 parameter


def aircraft_code(name: str) -> float:
    """The MP_AIRCRAFT value of aircraft ``name`` (0.0 for an aircraft without a code)."""
    return AIRCRAFT_CODES.get(name, 0.0)


def aircraft_from_code(code: float) -> str | None:
    """The aircraft a vehicle's MP_AIRCRAFT names, or None when it names none we know."""
    return next((name for name, c in AIRCRAFT_CODES.items() if c == code), None)


def check_run_id(run_id: int) -> int:
    """A run id as the SITL and companion take it: a whole number 1..RUN_ID_MAX."""
    if isinstance(run_id, bool) or not isinstance(run_id, int) or not 1 <= run_id <= RUN_ID_MAX:
        raise ValueError(f"run id {run_id!r}: expected a whole number 1..{RUN_ID_MAX} (exact in a REAL32 parameter)")
    return run_id


# ---------------------------------------------------------------- one SITL per instance
# A running SITL of instance N holds udp port 18570 + 20 N (bound for its lifetime; nothing is
# sent there), so a second SITL of the same instance cannot start unnoticed: it fails to bind
# and says who holds the port (mavlink_defs.port_holder). Its streams still go out from fresh
# ports each start, so a listener can tell a restarted vehicle by its new address. With the
# stride of 20, no port of any role of instances 0..99 equals another's, here or in ports()
# (18570..20550 lies above 14540..16530 and 7447..9427).
SITL_LOCK_PORT_BASE = 18570


def sitl_lock_port(instance: int) -> int:
    """The udp port SITL instance ``instance`` (0..99) holds while it runs."""
    ports(instance)  # InstanceError outside 0..99
    return SITL_LOCK_PORT_BASE + PORT_STRIDE * instance
