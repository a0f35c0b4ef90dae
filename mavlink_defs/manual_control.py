"""The wire convention of MANUAL_CONTROL (MAVLink common.xml, message 69), in one place.

Both sides import this: the companion to encode its stick commands, the SITL to decode
them. Fields, as modpilot uses them (``target`` = 1, the own-ship's sysid):

=====  =====================  ===============  ===========================
field  meaning                range            +1000 means
=====  =====================  ===============  ===========================
x      pitch                  -1000 .. 1000    stick forward (nose down)
y      roll                   -1000 .. 1000    stick right (roll right)
z      thrust                     0 .. 1000    full thrust
r      yaw                    -1000 .. 1000    right pedal (nose right)
=====  =====================  ===============  ===========================

``INT16_MAX`` (32767) marks an axis as invalid: the receiver holds that axis's last value.
"""
from __future__ import annotations

from typing import NamedTuple

INT16_MAX = 32767
AXIS_MIN = {"x": -1000, "y": -1000, "z": 0, "r": -1000}
AXIS_MAX = {"x": 1000, "y": 1000, "z": 1000, "r": 1000}


class StickCommand(NamedTuple):
    """Normalised controls in JSBSim's convention (field names as ``sitl.Controls``)."""

    aileron_norm: float
    elevator_norm: float
    rudder_norm: float
    throttle_norm: float


def clip(value: float, low: float, high: float) -> float:
    """``value`` held to ``low .. high`` (the one clip of the stick ranges, used on both sides; NaN stays NaN)."""
    return low if value < low else high if value > high else value


def stick_to_manual_control(stick: StickCommand) -> tuple[int, int, int, int]:
    """MANUAL_CONTROL (x, y, z, r) for a stick command (values clipped to the field ranges)."""
    return (round(clip(float(stick.elevator_norm), -1, 1) * 1000),
            round(clip(float(stick.aileron_norm), -1, 1) * 1000),
            round(clip(float(stick.throttle_norm), 0, 1) * 1000),
            round(clip(float(stick.rudder_norm), -1, 1) * 1000))


def manual_control_to_stick(x: int, y: int, z: int, r: int, last: StickCommand | None = None
                            ) -> tuple[StickCommand, int]:
    """Decode MANUAL_CONTROL: (stick command, number of axes that were out of range and clamped).

    An axis at INT16_MAX keeps its value from ``last`` (or neutral / idle without one).
    """
    last = last or StickCommand(0.0, 0.0, 0.0, 0.0)
    clamped = 0
    values = {}
    for axis, raw in (("x", x), ("y", y), ("z", z), ("r", r)):
        if raw == INT16_MAX:
            values[axis] = None
            continue
        if raw < AXIS_MIN[axis] or raw > AXIS_MAX[axis]:
            clamped += 1
            raw = min(AXIS_MAX[axis], max(AXIS_MIN[axis], raw))
        values[axis] = raw / 1000.0
    stick = StickCommand(
        aileron_norm=last.aileron_norm if values["y"] is None else values["y"],
        elevator_norm=last.elevator_norm if values["x"] is None else values["x"],
        rudder_norm=last.rudder_norm if values["r"] is None else values["r"],
        throttle_norm=last.throttle_norm if values["z"] is None else values["z"],
    )
    return stick, clamped
