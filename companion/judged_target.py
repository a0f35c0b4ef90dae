"""The target as the companion judges its missions: its recent reports fitted, not the latest one.

The mission judge (``companion.sequence``) decides handovers and the mission's end on what the
companion sees. Over a noisy ADS-B link one report is tens of metres off (the link's noise grade:
``sitl.link_spec``), and at tracking range that is degrees of line of sight -- Eq. 11's
|h^t - psi| < 5 deg held for 30 s then fails on the noise, not on the flight. :class:`TargetFit`
keeps the distinct reports of the last ``window_s`` (a held report is not a new one) and fits
each coordinate with a straight line in time, read at now: the reports' noise averaged, a late
report moved on by the fitted velocity. The modules still fly the raw telemetry they were
trained on; only the judge sees the fit.
"""
from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from .geometry import Kinematics

EARTH_RADIUS_M = 6_371_000.0  # the small-offset conversions to and from degrees (a few km: < 1 m off)
MIN_REPORTS = 3


def moved_to(target: Kinematics, lat_deg: float, lon_deg: float, alt_m: float) -> Kinematics:
    """A copy of ``target`` (a NamedTuple, e.g. ``sitl.state.AircraftState``, or a dataclass, e.g.
    ``companion.link.Track``) at another position, every other field as reported."""
    if hasattr(target, "_replace"):
        return target._replace(lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)
    if dataclasses.is_dataclass(target):
        return dataclasses.replace(target, lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)
    raise TypeError(f"a target of type {type(target).__name__}: expected a NamedTuple or a dataclass")


class TargetFit:
    """The distinct target reports of the last ``window_s``, fitted; ``update`` once per agent step."""

    def __init__(self, window_s: float, step_s: float):
        if not window_s > 0.0:
            raise ValueError(f"judge window {window_s!r} s: expected > 0")
        self.window_s, self.step_s = window_s, step_s
        self.reset()

    def reset(self) -> None:
        self._last: tuple[float, float, float] | None = None
        self._reports: deque[tuple[float, float, float, float]] = deque()  # (t, lat, lon, alt)
        self._t_s = 0.0

    def update(self, target: Kinematics) -> Kinematics:
        """This step's report in; the target where the fit of the window puts it now out."""
        self._t_s += self.step_s
        where = (target.lat_deg, target.lon_deg, target.alt_m)
        if where != self._last:  # a new report (a held one repeats the last exactly)
            self._reports.append((self._t_s, *where))
            self._last = where
        while self._reports and self._reports[0][0] < self._t_s - self.window_s:
            self._reports.popleft()
        if len(self._reports) < MIN_REPORTS:
            return target
        # offsets from the newest report, flat (a window is a few km at most: the earth's curvature
        # drops its far end by < 1 m), so that "up" is the vertical here, not at a point far away
        data = np.asarray(self._reports)
        lat0, lon0, alt0 = data[-1, 1:]
        offsets = np.column_stack((np.radians(data[:, 1] - lat0) * EARTH_RADIUS_M,
                                   np.radians(data[:, 2] - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0)),
                                   data[:, 3] - alt0))
        north, east, up = np.polynomial.polynomial.polyfit(data[:, 0] - self._t_s, offsets, 1)[0]  # at t = now
        return moved_to(target, lat0 + math.degrees(north / EARTH_RADIUS_M),
                        lon0 + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(lat0)))), alt0 + up)
