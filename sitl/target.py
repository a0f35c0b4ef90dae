"""The target aircraft: a kinematic point mass flying a list of segments.

A :class:`Segment` holds a heading rate, a climb rate and a speed for a while; the last
segment of a list lasts to the end of the flight. The paper's scripted manoeuvres
(:class:`Manoeuvre`: straight, turn, S-turn) are converted to segments and fly the same
trajectory as before segments existed (tested against numbers recorded from that code).

Kinematics, per step of ``dt``: the heading advances at the segment's rate (midpoint
heading over the step: exact for a constant-rate turn's chord); the speed moves toward
the segment's speed by at most ``acceleration * dt`` (a bounded acceleration, 5 ft/s^2
by default: a jet's thrust margin, not an instant jump); the altitude changes at the
climb rate until it reaches the envelope's floor or ceiling, where climbing stops. The
pitch is the flight-path angle (the target flies at zero angle of attack). Position is
integrated on the WGS-84 ellipsoid with the local radii of curvature, consistent with
JSBSim's geodetic own-ship over the paper's 70 km distances.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Sequence

from .errors import ScenarioError
from .state import FT_TO_M, AircraftState

G_MPS2 = 9.80665
WGS84_A_M = 6_378_137.0
WGS84_E2 = 6.69437999014e-3

MANOEUVRES = ("straight", "turn", "s-turn")
S_TURN_COVER_S = 36_000.0  # an S-turn becomes alternating segments for 10 h of flight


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


def _ecef_m(lat_rad: float, lon_rad: float, alt_m: float) -> tuple[float, float, float]:
    s = math.sin(lat_rad)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    return ((n + alt_m) * math.cos(lat_rad) * math.cos(lon_rad),
            (n + alt_m) * math.cos(lat_rad) * math.sin(lon_rad),
            (n * (1.0 - WGS84_E2) + alt_m) * s)


def line_of_sight_azimuth_rad(from_lat_deg: float, from_lon_deg: float, from_alt_m: float,
                              to_lat_deg: float, to_lon_deg: float, to_alt_m: float) -> float:
    """The direction of the line of sight from A to B, as a true azimuth *at B* (exact,
    through ECEF: at 100 km the meridians converge by up to a degree)."""
    a = _ecef_m(math.radians(from_lat_deg), math.radians(from_lon_deg), from_alt_m)
    lat, lon = math.radians(to_lat_deg), math.radians(to_lon_deg)
    b = _ecef_m(lat, lon, to_alt_m)
    dx, dy, dz = (q - p for p, q in zip(a, b))
    north = (-math.sin(lat) * math.cos(lon) * dx - math.sin(lat) * math.sin(lon) * dy
             + math.cos(lat) * dz)
    east = -math.sin(lon) * dx + math.cos(lon) * dy
    return math.atan2(east, north)


@dataclass(frozen=True, slots=True)
class Segment:
    """One leg of the target's flight, in the scenario file's units.

    ``turn_rate_deg_s`` + right / - left; ``climb_rate_fps`` + up; ``speed_fps`` the true
    airspeed to change toward (``None``: keep the speed it has). ``duration_s`` is ignored
    for the last segment of a list, which lasts to the end of the flight.
    """

    duration_s: float = math.inf
    turn_rate_deg_s: float = 0.0
    climb_rate_fps: float = 0.0
    speed_fps: float | None = None

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ScenarioError(f"target segment duration_s={self.duration_s!r}: expected > 0")
        if self.speed_fps is not None and not self.speed_fps > 0:
            raise ScenarioError(f"target segment speed_fps={self.speed_fps!r}: expected > 0")


@dataclass(frozen=True, slots=True)
class Envelope:
    """Where the target may fly: an altitude floor and ceiling (climbing stops there) and
    the largest rate at which its speed changes toward a segment's speed."""

    floor_m: float = 3_000.0 * FT_TO_M
    ceiling_m: float = 45_000.0 * FT_TO_M
    acceleration_mps2: float = 5.0 * FT_TO_M

    def __post_init__(self) -> None:
        if not self.floor_m < self.ceiling_m:
            raise ScenarioError(f"target floor {self.floor_m!r} m must be below its ceiling {self.ceiling_m!r} m")
        if not self.acceleration_mps2 > 0:
            raise ScenarioError(f"target acceleration {self.acceleration_mps2!r} m/s^2: expected > 0")


@dataclass(frozen=True, slots=True)
class Manoeuvre:
    """The paper's heading programmes (the ``[target.manoeuvre]`` tables). Times count
    from the start of the flight (or of the programme, after a handover).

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
        if not self.start_s >= 0:
            raise ScenarioError(f"target manoeuvre start_s={self.start_s!r}: expected >= 0")
        if self.kind == "s-turn" and self.reverse_s <= 0:
            raise ScenarioError(f"target manoeuvre reverse_s={self.reverse_s!r}: expected > 0")

    def segments(self) -> tuple[Segment, ...]:
        """The same heading programme as segments (speed and altitude held)."""
        start = self.start_s
        lead = (Segment(start),) if start > 0 else ()
        if self.kind == "straight" or self.rate_deg_s == 0:
            return (Segment(),)
        if self.kind == "turn":
            if not self.turn_deg:
                return lead + (Segment(turn_rate_deg_s=self.rate_deg_s),)
            turn_s = abs(self.turn_deg) / abs(self.rate_deg_s)
            return lead + (Segment(turn_s, self.rate_deg_s), Segment())
        legs = round(S_TURN_COVER_S / self.reverse_s) + 1  # s-turn: alternate for hours
        return lead + tuple(Segment(self.reverse_s, self.rate_deg_s if k % 2 == 0 else -self.rate_deg_s)
                            for k in range(legs))


def as_segments(flight: Manoeuvre | Sequence[Segment] | None) -> tuple[Segment, ...]:
    """A flight programme as segments: a manoeuvre converted, a list checked, ``None`` straight."""
    if flight is None:
        return (Segment(),)
    if isinstance(flight, Manoeuvre):
        return flight.segments()
    segments = tuple(flight)
    if not segments or not all(isinstance(s, Segment) for s in segments):
        raise ScenarioError(f"target flight {flight!r}: expected a Manoeuvre or a non-empty list of Segments")
    return segments


class Target:
    """The kinematic target. ``reset`` places it, ``step`` advances it by ``dt_s``."""

    def __init__(self, flight: Manoeuvre | Sequence[Segment] | None = None,
                 envelope: Envelope | None = None):
        self.envelope = envelope or Envelope()
        self._program(as_segments(flight))
        self.reset(0.0, 0.0, 1000.0, 0.0, 100.0)

    @property
    def segments(self) -> tuple[Segment, ...]:
        return self._segments

    def _program(self, segments: tuple[Segment, ...]) -> None:
        self._segments = segments
        starts, t = [], 0.0
        for s in segments:
            starts.append(t)
            t += s.duration_s
        self._starts = starts

    def segment_at(self, t_s: float) -> Segment:
        """The segment flown ``t_s`` after the programme began (the last one lasts)."""
        return self._segments[bisect.bisect_right(self._starts, t_s) - 1]

    def reset(self, lat_deg: float, lon_deg: float, alt_m: float, psi_rad: float,
              speed_mps: float, time_s: float = 0.0, *,
              flight: Manoeuvre | Sequence[Segment] | None = None,
              envelope: Envelope | None = None) -> AircraftState:
        """Place the target; ``flight`` and ``envelope``, when given, replace the current ones.
        The altitude is kept within the envelope's floor and ceiling."""
        if flight is not None:
            self._program(as_segments(flight))
        if envelope is not None:
            self.envelope = envelope
        self._lat = math.radians(lat_deg)
        self._lon = math.radians(lon_deg)
        self._alt_m = min(max(alt_m, self.envelope.floor_m), self.envelope.ceiling_m)
        self._psi = psi_rad % (2 * math.pi)
        self._speed = speed_mps
        self._climb = 0.0
        self._time_s = time_s
        self._epoch_s = time_s
        self._rate = math.radians(self.segment_at(0.0).turn_rate_deg_s)
        return self.state()

    def restart(self, flight: Manoeuvre | Sequence[Segment] | None = None) -> None:
        """Start (a new) flight programme now: its times count from this instant."""
        if flight is not None:
            self._program(as_segments(flight))
        self._epoch_s = self._time_s

    restart_manoeuvre = restart  # the name before segments existed

    def step(self, dt_s: float) -> AircraftState:
        # Rounded to the nanosecond: 50 steps of 0.2 s must count as 10 s, not 9.99999...
        seg = self.segment_at(round(self._time_s - self._epoch_s, 9))
        self._rate = math.radians(seg.turn_rate_deg_s)
        v0 = self._speed
        v1 = v0 if seg.speed_fps is None else self._toward(v0, seg.speed_fps * FT_TO_M, dt_s)
        alt1, self._climb = self._climbed(seg.climb_rate_fps * FT_TO_M, dt_s)
        v_mean = 0.5 * (v0 + v1)
        horizontal = v_mean * math.cos(self._flight_path(v_mean))
        psi_mid = self._psi + 0.5 * self._rate * dt_s
        r_north, r_east = radii_of_curvature_m(self._lat, 0.5 * (self._alt_m + alt1))
        distance = horizontal * dt_s
        self._lat += distance * math.cos(psi_mid) / r_north
        self._lon += distance * math.sin(psi_mid) / r_east
        self._psi = (self._psi + self._rate * dt_s) % (2 * math.pi)
        self._alt_m, self._speed = alt1, v1
        self._time_s += dt_s
        return self.state()

    def _toward(self, speed_mps: float, goal_mps: float, dt_s: float) -> float:
        limit = self.envelope.acceleration_mps2 * dt_s
        return speed_mps + min(limit, max(-limit, goal_mps - speed_mps))

    def _climbed(self, climb_mps: float, dt_s: float) -> tuple[float, float]:
        """Altitude and climb rate after climbing at ``climb_mps`` for ``dt_s``: the climb
        stops at the envelope's floor and ceiling."""
        if climb_mps == 0.0:
            return self._alt_m, 0.0
        alt = self._alt_m + climb_mps * dt_s
        held = min(max(alt, self.envelope.floor_m), self.envelope.ceiling_m)
        return held, climb_mps if held == alt else (held - self._alt_m) / dt_s

    def _flight_path(self, speed_mps: float) -> float:
        if self._climb == 0.0 or speed_mps <= 0.0:
            return 0.0
        return math.asin(max(-1.0, min(1.0, self._climb / speed_mps)))

    def state(self) -> AircraftState:
        # A coordinated turn: bank angle tan(phi) = V * psi_dot / g; the body axes lie
        # along the velocity (pitch = flight-path angle), body rates from the Euler rates.
        speed, rate = self._speed, self._rate
        phi = math.atan2(speed * rate, G_MPS2)
        theta = self._flight_path(speed)
        horizontal = speed * math.cos(theta)
        return AircraftState(
            time_s=self._time_s,
            lat_deg=math.degrees(self._lat),
            lon_deg=math.degrees(self._lon),
            alt_m=self._alt_m,
            vn_mps=horizontal * math.cos(self._psi),
            ve_mps=horizontal * math.sin(self._psi),
            vd_mps=-self._climb + 0.0,
            u_mps=speed,
            v_mps=0.0,
            w_mps=0.0,
            phi_rad=phi,
            theta_rad=theta,
            psi_rad=self._psi,
            p_rps=-rate * math.sin(theta) + 0.0,
            q_rps=rate * math.sin(phi) * math.cos(theta),
            r_rps=rate * math.cos(phi) * math.cos(theta),
            tas_mps=speed,
        )
