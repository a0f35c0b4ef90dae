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


def custom_modes(dialect) -> tuple[int, int]:
    """(companion in control, failsafe): the HEARTBEAT custom_mode values of our dialect."""
    return dialect.MODPILOT_CUSTOM_MODE_COMPANION, dialect.MODPILOT_CUSTOM_MODE_FAILSAFE
