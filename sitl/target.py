"""The target aircraft: a kinematic point mass flying scripted manoeuvres.

It flies at constant speed and altitude; its heading follows a :class:`Manoeuvre`
(straight and level, a constant-rate turn from a given time, or an S-turn). Position
is integrated on the WGS-84 ellipsoid with the local radii of curvature, so it is
consistent with JSBSim's geodetic own-ship over the paper's 70 km distances.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ScenarioError
from .state import AircraftState

G_MPS2 = 9.80665
WGS84_A_M = 6_378_137.0
WGS84_E2 = 6.69437999014e-3

MANOEUVRES = ("straight", "turn", "s-turn")


def radii_of_curvature_m(lat_rad: float, alt_m: float) -> tuple[float, float]:
    """WGS-84 radii at ``lat_rad``: metres per radian of latitude and of longitude."""
    s = math.sin(lat_rad)
    w = math.sqrt(1.0 - WGS84_E2 * s * s)
    r_north = WGS84_A_M * (1.0 - WGS84_E2) / (w * w * w) + alt_m  # meridian radius
    r_east = (WGS84_A_M / w + alt_m) * math.cos(lat_rad)  # radius of the parallel
    return r_north, r_east


def offset_lat_lon_deg(lat_deg: float, lon_deg: float, alt_m: float,
                       north_m: float, east_m: float) -> tuple[float, float]:
    """The point ``north_m``/``east_m`` away (local-tangent approximation, fine to ~100 km)."""
    r_north, r_east = radii_of_curvature_m(math.radians(lat_deg), alt_m)
    return lat_deg + math.degrees(north_m / r_north), lon_deg + math.degrees(east_m / r_east)


@dataclass(frozen=True, slots=True)
class Manoeuvre:
    """A heading programme. Times count from the start of the flight.

    * ``straight``: constant heading.
    * ``turn``: from ``start_s`` turn at ``rate_deg_s`` (+ right) until ``turn_deg`` of
      heading change (``0`` = keep turning), then straight.
    * ``s-turn``: from ``start_s`` turn at ``rate_deg_s``, reversing every ``reverse_s``.
    """

    kind: str = "straight"
    start_s: float = 0.0
    rate_deg_s: float = 0.0
    turn_deg: float = 0.0
    reverse_s: float = 30.0

    def __post_init__(self) -> None:
        if self.kind not in MANOEUVRES:
            raise ScenarioError(f"target manoeuvre kind={self.kind!r}: expected one of {MANOEUVRES}")
        if self.kind == "s-turn" and self.reverse_s <= 0:
            raise ScenarioError(f"target manoeuvre reverse_s={self.reverse_s!r}: expected > 0")

    def heading_rate_rad_s(self, t_s: float) -> float:
        """Commanded heading rate at manoeuvre time ``t_s``."""
        if self.kind == "straight" or t_s < self.start_s:
            return 0.0
        rate = math.radians(self.rate_deg_s)
        if self.kind == "turn":
            if self.turn_deg and abs(self.rate_deg_s) * (t_s - self.start_s) >= abs(self.turn_deg):
                return 0.0
            return rate
        leg = int((t_s - self.start_s) // self.reverse_s)  # s-turn
        return rate if leg % 2 == 0 else -rate


class Target:
    """The kinematic target. ``reset`` places it, ``step`` advances it by ``dt_s``."""

    def __init__(self, manoeuvre: Manoeuvre | None = None):
        self.manoeuvre = manoeuvre or Manoeuvre()
        self._epoch_s = 0.0
        self.reset(0.0, 0.0, 1000.0, 0.0, 100.0)

    def reset(self, lat_deg: float, lon_deg: float, alt_m: float, psi_rad: float,
              speed_mps: float, time_s: float = 0.0) -> AircraftState:
        self._lat = math.radians(lat_deg)
        self._lon = math.radians(lon_deg)
        self._alt_m = alt_m
        self._psi = psi_rad % (2 * math.pi)
        self._speed = speed_mps
        self._time_s = time_s
        self._epoch_s = time_s
        self._rate = self.manoeuvre.heading_rate_rad_s(0.0)
        return self.state()

    def restart_manoeuvre(self, manoeuvre: Manoeuvre | None = None) -> None:
        """Start (a new) manoeuvre programme now: its ``start_s`` counts from this instant."""
        if manoeuvre is not None:
            self.manoeuvre = manoeuvre
        self._epoch_s = self._time_s

    def step(self, dt_s: float) -> AircraftState:
        # Midpoint heading over the step: exact for a constant-rate turn's chord.
        # Rounded to the nanosecond: 50 steps of 0.2 s must count as 10 s, not 9.99999...
        self._rate = self.manoeuvre.heading_rate_rad_s(round(self._time_s - self._epoch_s, 9))
        psi_mid = self._psi + 0.5 * self._rate * dt_s
        r_north, r_east = radii_of_curvature_m(self._lat, self._alt_m)
        distance = self._speed * dt_s
        self._lat += distance * math.cos(psi_mid) / r_north
        self._lon += distance * math.sin(psi_mid) / r_east
        self._psi = (self._psi + self._rate * dt_s) % (2 * math.pi)
        self._time_s += dt_s
        return self.state()

    def state(self) -> AircraftState:
        # A coordinated turn: bank angle tan(phi) = V * psi_dot / g.
        phi = math.atan2(self._speed * self._rate, G_MPS2)
        return AircraftState(
            time_s=self._time_s,
            lat_deg=math.degrees(self._lat),
            lon_deg=math.degrees(self._lon),
            alt_m=self._alt_m,
            vn_mps=self._speed * math.cos(self._psi),
            ve_mps=self._speed * math.sin(self._psi),
            vd_mps=0.0,
            u_mps=self._speed,
            v_mps=0.0,
            w_mps=0.0,
            phi_rad=phi,
            theta_rad=0.0,
            psi_rad=self._psi,
            p_rps=0.0,
            q_rps=self._rate * math.sin(phi),
            r_rps=self._rate * math.cos(phi),
            tas_mps=self._speed,
        )
