"""Flying a mission plan's position items: the point each item flies to, and the law that flies to it.

The companion flies a plan's items through the same interface as the task's modules: the 100-value
observation of ``companion.observation`` with a *virtual target* where the real one would be. For a
waypoint the virtual target is the point itself; for a loiter (and a return's circle about home) it is
a carrot on the circle ``LEAD_DEG`` ahead of the vehicle in the loiter's direction (chasing it flies the
circle, from outside it as from inside); either is brought to within ``LOOKAHEAD_M`` on the line to it, so
that the observation's d^z is the height to fly to. ``PointPilot`` flies to that point in the stabilised mode:

* lateral: heading rate = ``heading_gain_per_s`` x the heading error to the point (the observation's
  ``ht_minus_psi``), limited to ``rate_max_deg_s`` -> the coordinated bank ``atan(V r / g)`` within
  ``bank_max_deg``;
* vertical: climb rate = ``altitude_gain_per_s`` x the point's height above the vehicle (``dz``) ->
  flight-path angle within +-``path_max_deg`` -> pitch = path + angle of attack (atan2(w, u)) + a PI on the
  flight-path error (the path flown from the body velocities);
* speed: a PI throttle about the trim throttle toward ``speed_mps`` (the cruise, or a DO_CHANGE_SPEED's);
* s_x = bank / the vehicle's roll limit, s_y = -pitch / its pitch limit, rudder 0 (the vehicle coordinates).

No simulator state: the observation alone, as every module sees it.
"""
from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from modpilot.mavlink_defs.manual_control import clip

from .geometry import wrap_pi
from .law_basics import G_MPS2, start_throttle
from .observation import INDEX, OBSERVATION_SIZE, SCALES, STATE_SIZE

LEAD_DEG = 35.0  # the loiter carrot's angle ahead of the vehicle about the centre
EARTH_RADIUS_M = 6_371_000.0  # the carrot's offset from the centre: a local flat frame (radii of a few km)


class PointTarget(NamedTuple):
    """A virtual target at rest (``companion.geometry.Kinematics``): where an item flies to."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    psi_rad: float = 0.0
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    vd_mps: float = 0.0


def _offset(lat_deg: float, lon_deg: float, north_m: float, east_m: float) -> tuple[float, float]:
    return (lat_deg + math.degrees(north_m / EARTH_RADIUS_M),
            lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat_deg)))))


def loiter_carrot(centre: tuple[float, float, float], radius_m: float, clockwise: bool, own) -> PointTarget:
    """The point on the circle about ``centre`` (lat, lon, alt) ``LEAD_DEG`` ahead of ``own`` (a
    Kinematics) in the loiter's direction (clockwise seen from above: bearings increasing)."""
    lat0, lon0, alt = centre
    north = math.radians(own.lat_deg - lat0) * EARTH_RADIUS_M
    east = math.radians(own.lon_deg - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    bearing = math.atan2(east, north) + math.radians(LEAD_DEG) * (1.0 if clockwise else -1.0)
    lat, lon = _offset(lat0, lon0, radius_m * math.cos(bearing), radius_m * math.sin(bearing))
    return PointTarget(lat, lon, alt)


ARRIVAL_MARGIN_M = 500.0  # a return heads for home until this near its circle, then circles it
LOOKAHEAD_M = 5000.0  # a virtual target is never farther than this (see _within_lookahead)


def _within_lookahead(target: PointTarget, own) -> PointTarget:
    """``target`` moved toward ``own`` to at most LOOKAHEAD_M away, at its altitude: the observation's d^z is
    measured in the own-ship's local level frame, which a point 100 km away lies 800 m below (the earth's
    curvature, d^2 / 2R); within 5 km that is 2 m, so d^z is the height to fly to."""
    north = math.radians(target.lat_deg - own.lat_deg) * EARTH_RADIUS_M
    east = math.radians(target.lon_deg - own.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(own.lat_deg))
    distance = math.hypot(north, east)
    if distance <= LOOKAHEAD_M:
        return target
    k = LOOKAHEAD_M / distance
    lat, lon = _offset(own.lat_deg, own.lon_deg, north * k, east * k)
    return PointTarget(lat, lon, target.alt_m)


def item_target(kind: str, point: tuple[float, float, float], radius_m: float, clockwise: bool, own) -> PointTarget:
    """The virtual target of a plan item of ``kind`` ("waypoint", "loiter", "return"; ``sitl.plan.KINDS``)
    whose point is ``point`` (lat, lon, alt AMSL; a return's: home) for the vehicle at ``own``: the point
    itself for a waypoint, the carrot on the circle of ``radius_m`` for a loiter, and for a return the point
    until within ``radius_m`` + ARRIVAL_MARGIN_M of it, then the carrot -- each at most LOOKAHEAD_M away, on
    the line to it."""
    if kind == "waypoint":
        return _within_lookahead(PointTarget(*point), own)
    if kind == "return":
        north = math.radians(own.lat_deg - point[0]) * EARTH_RADIUS_M
        east = math.radians(own.lon_deg - point[1]) * EARTH_RADIUS_M * math.cos(math.radians(point[0]))
        if math.hypot(north, east) > radius_m + ARRIVAL_MARGIN_M:
            return _within_lookahead(PointTarget(*point), own)
    elif kind != "loiter":
        raise ValueError(f"item kind {kind!r}: expected 'waypoint', 'loiter' or 'return'")
    return _within_lookahead(loiter_carrot(point, radius_m, clockwise, own), own)


class PointGains(NamedTuple):
    heading_gain_per_s: float = 0.6
    rate_max_deg_s: float = 3.0
    bank_max_deg: float = 38.0  # a 3 km circle at 150 m/s; within the stabilised mode's 45 deg roll limit
    altitude_gain_per_s: float = 0.05
    path_max_deg: float = 5.0
    path_p: float = 1.0  # pitch per radian of flight-path error (beyond the path and angle of attack)
    path_i_per_s: float = 0.2
    speed_mps: float = 150.0  # the cruise of both shipped types (~490 ft/s at 25,000 ft)
    speed_p: float = 0.05
    speed_i_per_s: float = 0.01


class PointPilot:
    """Flies to the virtual target in the stabilised mode (see the module's docstring)."""

    def __init__(self, name: str = "point", gains: PointGains | None = None, agent_step_s: float = 0.2,
                 limits_deg: tuple[float, float] = (45.0, 15.0)):
        self.name, self.gains, self.step_s = name, gains or PointGains(), agent_step_s
        self.limits = tuple(math.radians(v) for v in limits_deg)
        self.speed_mps = self.gains.speed_mps  # the cruise; a plan's DO_CHANGE_SPEED sets another
        self.contract = None  # a shipped module's (companion.guidance.load_guidance sets it)
        self.last_inference_s = math.nan
        self.reset()

    def reset(self, trim_throttle: float | None = None, held_throttle: float | None = None) -> None:
        self.trim_throttle = start_throttle(trim_throttle, held_throttle)
        self._i_speed = self._i_path = 0.0

    def act(self, observation: np.ndarray) -> np.ndarray:
        if observation.shape != (OBSERVATION_SIZE,):
            raise ValueError(f"observation of shape {observation.shape}: expected ({OBSERVATION_SIZE},)")
        started = time.perf_counter()
        g = self.gains
        f = observation[-STATE_SIZE:].astype(np.float64) * SCALES
        u, w, phi = float(f[INDEX["u"]]), float(f[INDEX["w"]]), float(f[INDEX["phi"]])
        speed = max(float(np.hypot(u, w)), 30.0)
        rate_max = math.radians(g.rate_max_deg_s)
        rate = clip(g.heading_gain_per_s * wrap_pi(float(f[INDEX["ht_minus_psi"]])), -rate_max, rate_max)
        bank = clip(math.atan(speed * rate / G_MPS2), -math.radians(g.bank_max_deg), math.radians(g.bank_max_deg))
        path_max = math.radians(g.path_max_deg)
        climb = g.altitude_gain_per_s * float(f[INDEX["dz"]])
        path = clip(math.asin(clip(climb / speed, -1.0, 1.0)), -path_max, path_max)
        # the flight-path angle flown, from the body velocities: -vd / V (the 3-2-1 rotation's down row)
        theta, v = float(f[INDEX["theta"]]), float(f[INDEX["v"]])
        vd = -u * math.sin(theta) + v * math.sin(phi) * math.cos(theta) + w * math.cos(phi) * math.cos(theta)
        path_err = path - math.asin(clip(-vd / speed, -1.0, 1.0))
        self._i_path = clip(self._i_path + g.path_i_per_s * path_err * self.step_s, -path_max, path_max)
        pitch = path + math.atan2(w, u) * math.cos(phi) + g.path_p * path_err + self._i_path
        speed_err = self.speed_mps - speed
        tau = self.trim_throttle + g.speed_p * speed_err + self._i_speed
        if 0.0 < tau < 1.0 or (tau >= 1.0) != (speed_err > 0.0):  # integrate only unsaturated
            self._i_speed = clip(self._i_speed + g.speed_i_per_s * speed_err * self.step_s, -1.0, 1.0)
        action = np.array([clip(bank / self.limits[0], -1.0, 1.0), clip(-pitch / self.limits[1], -1.0, 1.0),
                           clip(tau, 0.0, 1.0), 0.0], dtype=np.float32)
        self.last_inference_s = time.perf_counter() - started
        return action


__all__ = ["LEAD_DEG", "LOOKAHEAD_M", "PointGains", "PointPilot", "PointTarget", "item_target", "loiter_carrot"]
