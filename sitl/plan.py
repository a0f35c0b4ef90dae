"""The vehicle's mission plan: the items a fixed-wing at altitude flies, checked on upload, and where the
flight is in them.

An item is a MISSION_ITEM_INT's fields (``PlanItem``), kept as they came so that a download gives back
exactly what was uploaded. Seq 0 is the first item to fly (MAVLink's convention, PX4's and QGroundControl's
for a generic autopilot; home is HOME_POSITION, not item 0 as ArduPilot keeps it).

The commands (``MAV_CMD``) and how each is accepted (``check_item``: the MAV_MISSION_RESULT of one item)
and reached (``PlanProgress``):

=======================  ====================================================  =========================================
command                  parameters                                            reached
=======================  ====================================================  =========================================
NAV_WAYPOINT (16)        p2 acceptance radius (m, 0: ``WP_RADIUS_M``); x y z   within the radius of the point, or past
                                                                               the line through it square to the leg
NAV_LOITER_UNLIM (17)    p3 radius (m, 0: ``LOITER_RADIUS_M``; < 0 counter-    never: the vehicle circles until the plan
                         clockwise); x y z                                     is moved on (MISSION_SET_CURRENT)
NAV_LOITER_TURNS (18)    p1 turns; p3 radius as above; x y z                   p1 turns about the centre once on the
                                                                               circle (within WP_RADIUS_M of it)
NAV_LOITER_TIME (19)     p1 seconds; p3 radius as above; x y z                 p1 s after arriving on the circle
NAV_RETURN_TO_LAUNCH     none                                                  on the loiter circle about home; the
(20)                                                                           vehicle circles home from then on
DO_CHANGE_SPEED (178)    p1 speed type (0 airspeed, 1 ground speed); p2 m/s     at once: the speed of the items
                         (-1: no change)                                       after it
DO_FOLLOW (32)           p1 the system id to follow (2, the target)            when its pilot says the follow held: the
                                                                               companion moves the plan on
=======================  ====================================================  =========================================

Position items take a global frame (``GLOBAL_FRAMES``: z above mean sea level, or above home in the
``_RELATIVE_ALT`` frames); the others any of those or MAV_FRAME_MISSION. Anything else -- TAKEOFF, LAND,
an unknown command -- is MAV_MISSION_UNSUPPORTED, a frame outside these MAV_MISSION_UNSUPPORTED_FRAME, a
parameter out of range MAV_MISSION_INVALID_PARAMn (x: PARAM5_X, y: PARAM6_Y, z: PARAM7).

After the last item the plan is complete and the vehicle circles where it ended (the last position item's
point, home after a return), as ArduPlane does.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from modpilot.mavlink_defs import modpilot as mav
from modpilot.mavlink_defs.identity import TARGET_SYSID
from modpilot.mavlink_defs.mission_items import KINDS, RELATIVE_FRAMES, kind_of

from .target import radii_of_curvature_m

WP_RADIUS_M = 500.0  # a waypoint's acceptance radius when its p2 is 0 (a fixed wing at 100-140 m/s)
LOITER_RADIUS_M = 3000.0  # a loiter's radius when its p3 is 0 (a 38 degree bank at 150 m/s)
MIN_LOITER_RADIUS_M = 1500.0  # tighter than this needs more bank than the stabilised mode allows (45 deg at 120 m/s)
MAX_RADIUS_M = 20_000.0
ALT_RANGE_M = (150.0, 15_000.0)  # above mean sea level: what the aircraft models fly
SPEED_RANGE_MPS = (60.0, 250.0)  # DO_CHANGE_SPEED's p2
MAX_LOITER_S = 3600.0
MAX_TURNS = 100.0
MAX_ITEMS = 64  # MISSION_COUNT above this: MAV_MISSION_NO_SPACE

WAYPOINT, LOITER_UNLIM, LOITER_TURNS, LOITER_TIME, RETURN = (
    mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_UNLIM, mav.MAV_CMD_NAV_LOITER_TURNS, mav.MAV_CMD_NAV_LOITER_TIME,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
CHANGE_SPEED, FOLLOW = mav.MAV_CMD_DO_CHANGE_SPEED, mav.MAV_CMD_DO_FOLLOW
POSITION_COMMANDS = frozenset({WAYPOINT, LOITER_UNLIM, LOITER_TURNS, LOITER_TIME})
LOITERS = frozenset({LOITER_UNLIM, LOITER_TURNS, LOITER_TIME})
SUPPORTED_COMMANDS = POSITION_COMMANDS | {RETURN, CHANGE_SPEED, FOLLOW}
GLOBAL_FRAMES = frozenset({mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT}) | RELATIVE_FRAMES
ANY_FRAMES = GLOBAL_FRAMES | {mav.MAV_FRAME_MISSION}


@dataclass(frozen=True)
class PlanItem:
    """One mission item as MISSION_ITEM_INT carries it (x, y: degrees x 1e7; z: metres in ``frame``)."""

    command: int
    frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1

    @property
    def kind(self) -> str:
        return kind_of(self.command)

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7

    def alt_amsl_m(self, home_alt_m: float) -> float:
        return self.z + (home_alt_m if self.frame in RELATIVE_FRAMES else 0.0)

    @property
    def loiter_radius_m(self) -> float:
        """The circle's radius (p3, 0: the default); the sign of p3 is the direction (< 0 counter-clockwise)."""
        return abs(self.param3) or LOITER_RADIUS_M

    @property
    def acceptance_radius_m(self) -> float:
        return self.param2 or WP_RADIUS_M


def item_from_float(msg) -> PlanItem:
    """A MISSION_ITEM (degrees as floats) as a PlanItem; a coordinate that is no number stays out of range."""
    def e7(deg: float) -> int:
        return int(round(deg * 1e7)) if math.isfinite(deg) and abs(deg) < 1e3 else 2**31 - 1

    return PlanItem(msg.command, msg.frame, msg.param1, msg.param2, msg.param3, msg.param4, e7(msg.x), e7(msg.y),
                    msg.z, msg.autocontinue)


def item_from_int(msg) -> PlanItem:
    return PlanItem(msg.command, msg.frame, msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z,
                    msg.autocontinue)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def check_item(item: PlanItem, home_alt_m: float) -> int:
    """The MAV_MISSION_RESULT of ``item`` on a vehicle whose home is ``home_alt_m`` above sea level:
    MAV_MISSION_ACCEPTED, or why it cannot be flown (see the module's table)."""
    c = item.command
    if c not in SUPPORTED_COMMANDS:
        return mav.MAV_MISSION_UNSUPPORTED
    if item.frame not in (GLOBAL_FRAMES if c in POSITION_COMMANDS else ANY_FRAMES):
        return mav.MAV_MISSION_UNSUPPORTED_FRAME
    if c in POSITION_COMMANDS:
        if not -90.0 <= item.lat_deg <= 90.0:
            return mav.MAV_MISSION_INVALID_PARAM5_X
        if not -180.0 <= item.lon_deg <= 180.0:
            return mav.MAV_MISSION_INVALID_PARAM6_Y
        if not (_finite(item.z) and ALT_RANGE_M[0] <= item.alt_amsl_m(home_alt_m) <= ALT_RANGE_M[1]):
            return mav.MAV_MISSION_INVALID_PARAM7
    if c == WAYPOINT and not (_finite(item.param2) and 0.0 <= item.param2 <= MAX_RADIUS_M):
        return mav.MAV_MISSION_INVALID_PARAM2
    if c in LOITERS and not (_finite(item.param3) and (item.param3 == 0.0
                                                       or MIN_LOITER_RADIUS_M <= abs(item.param3) <= MAX_RADIUS_M)):
        return mav.MAV_MISSION_INVALID_PARAM3
    if c == LOITER_TURNS and not (_finite(item.param1) and 0.0 < item.param1 <= MAX_TURNS):
        return mav.MAV_MISSION_INVALID_PARAM1
    if c == LOITER_TIME and not (_finite(item.param1) and 0.0 < item.param1 <= MAX_LOITER_S):
        return mav.MAV_MISSION_INVALID_PARAM1
    if c == CHANGE_SPEED:
        if item.param1 not in (0.0, 1.0):
            return mav.MAV_MISSION_INVALID_PARAM1
        if not (item.param2 == -1.0 or (_finite(item.param2) and SPEED_RANGE_MPS[0] <= item.param2
                                        <= SPEED_RANGE_MPS[1])):
            return mav.MAV_MISSION_INVALID_PARAM2
    if c == FOLLOW and item.param1 != TARGET_SYSID:
        return mav.MAV_MISSION_INVALID_PARAM1
    return mav.MAV_MISSION_ACCEPTED


def offset_ne_m(from_lat_deg: float, from_lon_deg: float, to_lat_deg: float, to_lon_deg: float,
                alt_m: float = 0.0) -> tuple[float, float]:
    """(north, east) metres from one point to another (local tangent plane, fine to ~100 km)."""
    r_north, r_east = radii_of_curvature_m(math.radians(from_lat_deg), alt_m)
    return math.radians(to_lat_deg - from_lat_deg) * r_north, math.radians(to_lon_deg - from_lon_deg) * r_east


@dataclass
class _Leg:
    """What the item in progress has seen: where it started, when it arrived on its circle, its turns."""

    started_s: float
    start_ne_m: tuple[float, float]  # the vehicle's position when the item began, from the item's point
    arrived_s: float | None = None
    last_bearing_rad: float | None = None
    turned_rad: float = 0.0


@dataclass
class PlanProgress:
    """Where the flight is in ``items``: ``current`` (seq), whether it runs (``active``: the vehicle in
    AUTO), and the reached items. ``home``: (lat, lon, alt AMSL) of HOME_POSITION."""

    items: tuple[PlanItem, ...]
    home: tuple[float, float, float]
    current: int = 0
    active: bool = False
    started: bool = False  # flown in AUTO at some time (leaving AUTO pauses it)
    complete: bool = False
    speed_mps: float | None = None  # the last DO_CHANGE_SPEED's (None: the aircraft's cruise)
    _leg: _Leg | None = field(default=None, repr=False)

    def set_active(self, active: bool) -> None:
        """The vehicle entered (True) or left AUTO: the plan flies, or pauses where it is."""
        self.active = active and bool(self.items)
        self.started = self.started or self.active

    def set_current(self, seq: int) -> None:
        """Fly from item ``seq`` (a valid index) on: a new leg, the plan not complete."""
        if not 0 <= seq < len(self.items):
            raise IndexError(f"seq {seq}: expected 0 to {len(self.items) - 1}")
        self.current, self.complete, self._leg = seq, False, None

    def point(self, seq: int | None = None) -> tuple[float, float, float]:
        """(lat, lon, alt AMSL) item ``seq`` (default: the current one) flies to; a return's is home; a DO
        item's is the last position item's before it (home if none): where the vehicle circles meanwhile."""
        seq = self.current if seq is None else seq
        for item in reversed(self.items[: seq + 1]):
            if item.command in POSITION_COMMANDS:
                return item.lat_deg, item.lon_deg, item.alt_amsl_m(self.home[2])
            if item.command == RETURN:
                return self.home
        return self.home

    def step(self, t_s: float, lat_deg: float, lon_deg: float) -> list[int]:
        """The vehicle is at (lat, lon) at sim time ``t_s``: the seqs reached now, in order (DO items
        are reached the moment they become current, except a follow)."""
        reached: list[int] = []
        while self.active and not self.complete and self._reached(t_s, lat_deg, lon_deg):
            reached.append(self.current)
            self._advance()
        return reached

    def follow_done(self) -> list[int]:
        """The follow in progress held (its pilot says so): reached, the plan moves on."""
        if not self.items or self.complete or self.items[self.current].command != FOLLOW:
            return []
        seq = self.current
        self._advance()
        return [seq]

    def _advance(self) -> None:
        if self.current + 1 >= len(self.items):
            self.complete, self._leg = True, None
        else:
            self.current, self._leg = self.current + 1, None

    def _reached(self, t_s: float, lat_deg: float, lon_deg: float) -> bool:
        item = self.items[self.current]
        lat0, lon0, _ = self.point()
        ne = offset_ne_m(lat0, lon0, lat_deg, lon_deg)  # the vehicle from the item's point
        if self._leg is None:
            self._leg = _Leg(t_s, ne)
        leg = self._leg
        distance_m = math.hypot(*ne)
        if item.command == CHANGE_SPEED:
            if item.param2 != -1.0:
                self.speed_mps = item.param2
            return True
        if item.command == FOLLOW or item.command == LOITER_UNLIM:
            return False
        if item.command == WAYPOINT:
            # within the radius, or past the finish line: the line through the point square to the leg
            past = ne[0] * leg.start_ne_m[0] + ne[1] * leg.start_ne_m[1] < 0.0 and math.hypot(*leg.start_ne_m) > 0
            return distance_m <= item.acceptance_radius_m or past
        radius_m = item.loiter_radius_m if item.command != RETURN else LOITER_RADIUS_M
        if leg.arrived_s is None:
            if distance_m > radius_m + WP_RADIUS_M:
                return False
            leg.arrived_s = t_s
        if item.command == RETURN:
            return True
        if item.command == LOITER_TIME:
            return t_s - leg.arrived_s >= item.param1
        bearing = math.atan2(ne[1], ne[0])
        if leg.last_bearing_rad is not None:
            leg.turned_rad += math.remainder(bearing - leg.last_bearing_rad, 2 * math.pi)
        leg.last_bearing_rad = bearing
        return abs(leg.turned_rad) >= 2 * math.pi * item.param1


__all__ = ["ALT_RANGE_M", "GLOBAL_FRAMES", "KINDS", "LOITER_RADIUS_M", "MAX_ITEMS", "PlanItem", "PlanProgress",
           "SUPPORTED_COMMANDS", "WP_RADIUS_M", "check_item", "item_from_float", "item_from_int", "offset_ne_m"]
