"""What the hand-written laws share (``companion.guidance``, ``companion.plan_flight``): gravity, and where a
law's throttle starts when it becomes active."""
from __future__ import annotations

G_MPS2 = 9.80665
FALLBACK_THROTTLE = 0.7  # the trim throttle of both shipped types at 25,000 ft, 500 ft/s, rounded


def start_throttle(trim_throttle: float | None, held_throttle: float | None) -> float:
    """Where a law's throttle starts when it becomes active: the throttle held at a handover (bumpless),
    else the flight's trim, else the fallback."""
    start = held_throttle if held_throttle is not None else trim_throttle
    return FALLBACK_THROTTLE if start is None else float(start)


__all__ = ["FALLBACK_THROTTLE", "G_MPS2", "start_throttle"]
