"""The mission items modpilot's vehicle flies, by kind, and the frames whose altitude is above home: the one
table both sides read (``sitl.plan`` judges each item, ``companion.plan_pilot`` picks each one's module)."""
from __future__ import annotations

from . import modpilot as _mav

# MAV_CMD -> the item's kind, as a plan graph and the companion's status name it
KINDS = {_mav.MAV_CMD_NAV_WAYPOINT: "waypoint", _mav.MAV_CMD_NAV_LOITER_UNLIM: "loiter",
         _mav.MAV_CMD_NAV_LOITER_TURNS: "loiter", _mav.MAV_CMD_NAV_LOITER_TIME: "loiter",
         _mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: "return", _mav.MAV_CMD_DO_CHANGE_SPEED: "change_speed",
         _mav.MAV_CMD_DO_FOLLOW: "follow"}
# z above home (HOME_POSITION); the other global frames: above mean sea level
RELATIVE_FRAMES = frozenset({_mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, _mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})


def kind_of(command: int) -> str:
    """The kind of an item's command ("waypoint", ...), or "command N" for one the vehicle does not fly."""
    return KINDS.get(command, f"command {command}")


__all__ = ["KINDS", "RELATIVE_FRAMES", "kind_of"]
