"""What the guidance law reads from the observation: own state and the target's motion, SI.

Only the 100-value observation of ``companion.observation`` (5 stacked frames, scaled) --
what the networks see, what the telemetry carries; never the simulator's state. The
target's position is the own position + (d^x, d^y, d^z) in every frame. :class:`TargetTrack`
keeps those positions beyond the stack's 5 frames (one agent step apart) and fits them
with a quadratic in time: its slope is the target's velocity now, its curvature the
turn rate -- a least-squares fit over seconds, so that a noisy report (ADS-B, a lossy link)
does not become a noisy turn rate. :class:`ReportTrack` (the stabilised law's) counts only the
target's new reports and takes its heading from their HCA -- for a sparse, noisy link, where a
fit of every decision's held positions is a poor velocity. The own velocity comes from the body
velocities u, v, w (ground-referenced: ``companion.observation`` derives them from the NED
velocity) turned back to NED.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from .geometry import wrap_pi
from .observation import HISTORY, INDEX, SCALES, STATE_SIZE

_XY = [INDEX["x"], INDEX["y"]]  # what a handover shifts (companion.observation: the reference point)
_NOT_XY = [i for i in range(STATE_SIZE) if i not in _XY]


def _target_position(frame: np.ndarray) -> np.ndarray:
    """The target's (north, east, up) in one unscaled frame: own position + the offset to it."""
    return frame[[INDEX["x"], INDEX["y"], INDEX["z"]]] + frame[[INDEX["dx"], INDEX["dy"], INDEX["dz"]]]


def _continued(previous: np.ndarray | None, frames: np.ndarray) -> np.ndarray | None:
    """The (north, east, 0) shift that carries ``previous``'s positions into ``frames``' if this stack
    continues that one (its 4 older frames are that one's newest, up to one constant x, y shift: a
    handover moved the reference point); None if it does not (a new flight, a module not flying)."""
    if previous is None or not np.allclose(frames[:-1, _NOT_XY], previous[1:, _NOT_XY], rtol=1e-6, atol=1e-6):
        return None
    shifts = frames[:-1, _XY] - previous[1:, _XY]
    if np.ptp(shifts, axis=0).max() >= 1.0:
        return None
    return np.append(shifts.mean(axis=0), 0.0)


def _distinct_tail(frames: np.ndarray) -> np.ndarray:
    """The stack's frames that are history: after a reset the stack repeats the first frame."""
    distinct = 1
    while distinct < HISTORY and not np.array_equal(frames[-distinct], frames[-distinct - 1]):
        distinct += 1
    return frames[-distinct:]


class TargetTrack:
    """The target's recent positions, followed across decisions, and the fit of its motion.

    Each decision's stack shares 4 frames with the last one. If they match (up to a constant
    shift of x, y: a handover moved the reference point), the newest frame is appended;
    otherwise (a new flight, a module that was not flying) the track starts again from the
    stack's distinct frames -- after a reset the stack repeats the first frame.
    """

    def __init__(self, window_s: float, step_s: float, climb_degree: int = 2):
        self.step_s = step_s
        self.points: deque[np.ndarray] = deque(maxlen=max(3, round(window_s / step_s) + 1))
        self._frames: np.ndarray | None = None
        # the climb rate from a fit of this degree (1: a straight line -- a climb changes slowly, and a
        # quadratic's slope at the window's end is several times noisier over noisy altitude reports)
        self.climb_degree = climb_degree

    def reset(self) -> None:
        self.points.clear()
        self._frames = None

    def update(self, frames: np.ndarray) -> None:
        """Take one decision's unscaled frames (HISTORY x STATE_SIZE, oldest first)."""
        previous, self._frames = self._frames, frames
        shift = _continued(previous, frames)
        if shift is not None:
            for k, point in enumerate(self.points):
                self.points[k] = point + shift
            self.points.append(_target_position(frames[-1]))
            return
        self.points.clear()
        self.points.extend(_target_position(f) for f in _distinct_tail(frames))

    def motion(self) -> tuple[np.ndarray, float, float]:
        """(north, east velocity, turn rate + right, climb rate) now; zeros without history."""
        n = len(self.points)
        if n < 2:
            return np.zeros(2), 0.0, 0.0
        t = (np.arange(n) - (n - 1)) * self.step_s  # 0 = now
        pts = np.asarray(self.points)
        degree = 2 if n >= 4 else 1
        coef = np.polynomial.polynomial.polyfit(t, pts, degree)  # rows: constant, slope, (curvature)
        vel, climb = coef[1, :2], float(coef[1, 2])
        if degree == 2 and self.climb_degree == 1:
            climb = float(np.polynomial.polynomial.polyfit(t, pts[:, 2], 1)[1])
        rate = 0.0
        if degree == 2:
            acc = 2.0 * coef[2, :2]
            rate = float(vel[0] * acc[1] - vel[1] * acc[0]) / max(float(vel @ vel), 1.0)
        return vel, rate, climb


# ReportTrack: the target's heading from one report is its own heading (psi) -/+ HCA. Which sign: the
# one nearer the course of the last COURSE_WINDOW_S of positions where the two lie more than
# SIGN_SPLIT_DEG apart, else the one nearer the heading carried on at the fitted turn rate; and all the
# window's signs at once turned over where the positions follow the mirrored headings' path with less
# than MIRROR_SHARE of the residual (else a track begun on the wrong side of a tail chase, where the two
# sides lie a few degrees apart, would stay there).
COURSE_WINDOW_S = 6.0
SIGN_SPLIT_DEG = 20.0
MIRROR_SHARE = 0.7
NEW_REPORT_M = 0.5  # a report that moved less than this is the held one (float32 rounding is ~0.01 m)


class ReportTrack:
    """The target's motion from its distinct reports: its heading from HCA, its speed along that path.

    For a noisy, sparse link (ADS-B at 1-2 Hz, 30-90 m position noise, the last report held in
    between). :class:`TargetTrack` fits every decision's position, held ones included: a staircase
    whose quadratic end slope errs by 14-19 m/s (median) there (docs/guidance.md, "Its estimate of
    the target from the reports"). Here only new reports count, each at the decision it arrived. A
    report's heading cross angle HCA = |psi - psi^t| (Eq. 2's state, from the same report as its own
    psi) gives the target's heading but for a sign (psi^t = psi -/+ HCA), chosen as the constants
    above say; the turn rate is the slope of a straight line through the headings of the last
    ``rate_window_s``; the speed the least-squares fit of p_i = p_now - V * integral from t_i to now
    of (cos psi^t, sin psi^t) dt over the last ``window_s`` -- the path the headings draw, so a turn
    does not shorten it. The climb rate: a straight line through the altitudes. Same interface as
    :class:`TargetTrack`.
    """

    def __init__(self, window_s: float, rate_window_s: float, step_s: float):
        self.window_s, self.rate_window_s, self.step_s = window_s, rate_window_s, step_s
        self.keep_s = max(window_s, rate_window_s, COURSE_WINDOW_S)
        self.reports: deque[tuple[float, np.ndarray, float, float]] = deque()  # (s, north east up m, heading, psi rad)
        self.reset()

    def reset(self) -> None:
        self.reports.clear()
        self._frames: np.ndarray | None = None
        self._now_s = 0.0
        self._rate = 0.0  # the last motion()'s turn rate: it carries a heading on to the next report (_take)

    def update(self, frames: np.ndarray) -> None:
        """Take one decision's unscaled frames (HISTORY x STATE_SIZE, oldest first)."""
        previous, self._frames = self._frames, frames
        shift = _continued(previous, frames)
        if shift is None:  # start again from the stack's history
            self.reports.clear()
            history = _distinct_tail(frames)
            self._now_s = -self.step_s * len(history)
            for frame in history:
                self._take(frame)
            return
        if shift.any():
            self.reports = deque((t, p + shift, h, psi) for t, p, h, psi in self.reports)
        self._take(frames[-1])

    def _take(self, frame: np.ndarray) -> None:
        self._now_s += self.step_s
        position = _target_position(frame)
        last = self.reports[-1] if self.reports else None
        if last is not None and np.abs(position - last[1]).max() < NEW_REPORT_M:
            return  # the held report
        psi, hca = float(frame[INDEX["psi"]]), float(frame[INDEX["HCA"]])
        left, right = psi - hca, psi + hca
        course_now = self._course_of_positions(position)
        if course_now is not None and abs(wrap_pi(left - right)) > math.radians(SIGN_SPLIT_DEG):
            near = course_now
        elif last is not None:
            near = last[2] + self._rate * (self._now_s - last[0])
        else:
            near = course_now if course_now is not None else right
        heading = left if abs(wrap_pi(left - near)) < abs(wrap_pi(right - near)) else right
        if last is not None:
            heading = last[2] + wrap_pi(heading - last[2])  # unwrapped: a straight line can be fitted
        self.reports.append((self._now_s, position, heading, psi))
        while self.reports[0][0] < self._now_s - self.keep_s:
            self.reports.popleft()
        self._check_sides()

    def _check_sides(self) -> None:
        """Turn every report's sign over if the positions follow the mirrored headings' path better."""
        if len(self.reports) < 6 or self._now_s - self.reports[0][0] < 0.5 * self.window_s:
            return
        t = np.array([r[0] for r in self.reports])
        pts = np.array([r[1] for r in self.reports])
        headings = np.array([r[2] for r in self.reports])
        mirrored = np.unwrap(2.0 * np.array([r[3] for r in self.reports]) - headings)  # psi -/+ HCA the other way
        if _path_fit(t, pts, mirrored)[1] < MIRROR_SHARE * _path_fit(t, pts, headings)[1]:
            self.reports = deque((r[0], r[1], float(h), r[3]) for r, h in zip(self.reports, mirrored))

    def _course_of_positions(self, newest: np.ndarray) -> float | None:
        """The course of a straight line through the last COURSE_WINDOW_S of positions (with ``newest``)."""
        recent = [(r[0], r[1]) for r in self.reports if r[0] >= self._now_s - COURSE_WINDOW_S] + [(self._now_s, newest)]
        if len(recent) < 4 or self._now_s - recent[0][0] < 0.5 * COURSE_WINDOW_S:
            return None
        t = np.array([r[0] for r in recent])
        vel = np.polynomial.polynomial.polyfit(t, np.array([r[1][:2] for r in recent]), 1)[1]
        return math.atan2(vel[1], vel[0])

    def motion(self) -> tuple[np.ndarray, float, float]:
        """(north, east velocity, turn rate + right, climb rate) now; zeros without two reports."""
        if len(self.reports) < 2:
            return np.zeros(2), 0.0, 0.0
        t = np.array([r[0] for r in self.reports]) - self._now_s
        pts = np.array([r[1] for r in self.reports])
        headings = np.array([r[2] for r in self.reports])
        recent = t >= t[-1] - self.rate_window_s
        self._rate = 0.0
        if recent.sum() >= 2:
            self._rate = float(np.polynomial.polynomial.polyfit(t[recent], headings[recent], 1)[1])
        fitted = t >= -self.window_s
        t, pts, headings = t[fitted], pts[fitted], headings[fitted]
        if len(t) < 3:
            speed = float(np.hypot(*(pts[-1, :2] - pts[0, :2]))) / max(float(t[-1] - t[0]), self.step_s)
        else:
            speed = max(0.0, _path_fit(t, pts, headings)[0])
        climb = float(np.polynomial.polynomial.polyfit(t, pts[:, 2], 1)[1])
        return speed * np.array([math.cos(headings[-1]), math.sin(headings[-1])]), self._rate, climb


def _path_fit(t: np.ndarray, pts: np.ndarray, headings: np.ndarray) -> tuple[float, float]:
    """(speed, sum of squared residuals) of p_i = p_newest - V * integral from t_i to t_newest of
    (cos, sin) of the heading (trapezoids), least squares over p_newest (2) and V."""
    unit = np.c_[np.cos(headings), np.sin(headings)]
    steps = np.diff(t)[:, None] * 0.5 * (unit[1:] + unit[:-1])
    path = np.vstack([np.cumsum(steps[::-1], axis=0)[::-1], np.zeros((1, 2))])  # from t_i to the newest
    n = len(t)
    design = np.zeros((2 * n, 3))
    design[:n, 0], design[n:, 1] = 1.0, 1.0
    design[:, 2] = -np.concatenate([path[:, 0], path[:, 1]])
    solution, residual, *_ = np.linalg.lstsq(design, np.concatenate([pts[:, 0], pts[:, 1]]), rcond=None)
    return float(solution[2]), float(residual[0]) if len(residual) else 0.0


class Picture:
    """One decision's picture, SI (rad, m, m/s), from the stacked observation.

    Own: ``psi theta phi`` attitude, ``p q r`` body rates, ``alt`` altitude, ``speed`` (ground),
    ``alpha beta`` (from the ground-referenced body velocity: in level flight alpha is the
    pitch attitude, whatever the wind), ``vel`` NED velocity, ``gamma`` flight-path angle.
    Geometry: ``rel`` own -> target (north, east, up), ``distance`` D. Target (from ``track``,
    updated here): ``target_vel`` (north, east), ``target_rate`` turn rate (+ right),
    ``target_climb``; all zero until there is history (the first step of a flight).
    """

    def __init__(self, observation: np.ndarray, track: TargetTrack | ReportTrack):
        frames = observation.astype(np.float64).reshape(HISTORY, STATE_SIZE) * SCALES
        now = dict(zip(INDEX, frames[-1]))
        self.psi, self.theta, self.phi = now["psi"], now["theta"], now["phi"]
        self.p, self.q, self.r = now["p"], now["q"], now["r"]
        self.alt = now["z"]
        u, v, w = now["u"], now["v"], now["w"]
        self.speed = max(1.0, math.sqrt(u * u + v * v + w * w))
        self.alpha, self.beta = math.atan2(w, u), math.asin(max(-1.0, min(1.0, v / self.speed)))
        self.vel = ned_velocity(u, v, w, self.phi, self.theta, self.psi)
        self.gamma = math.asin(max(-1.0, min(1.0, -self.vel[2] / self.speed)))
        self.rel = np.array([now["dx"], now["dy"], now["dz"]])
        self.distance = now["D"]
        track.update(frames)
        self.target_vel, self.target_rate, self.target_climb = track.motion()

    def predict(self, own_lead_s: float, target_lead_s: float) -> None:
        """Bring the geometry forward to now, for telemetry ``own_lead_s`` old and target reports
        ``target_lead_s`` old: each aircraft moved on at its velocity for its delay (a constant-velocity
        predictor, as a Smith predictor's model of the dead time), the own heading at its turn rate."""
        target_moved = np.array([*self.target_vel, self.target_climb]) * target_lead_s
        own_moved = np.array([self.vel[0], self.vel[1], -self.vel[2]]) * own_lead_s  # NED -> north, east, up
        self.rel = self.rel + target_moved - own_moved
        self.distance = float(np.linalg.norm(self.rel))
        cos_theta = max(math.cos(self.theta), 0.1)
        psi_rate = (self.q * math.sin(self.phi) + self.r * math.cos(self.phi)) / cos_theta  # Euler kinematics
        self.psi = self.psi + psi_rate * own_lead_s


def course(d: np.ndarray) -> float:
    """The compass direction (rad, clockwise from north) of a (north, east, ...) vector."""
    return math.atan2(d[1], d[0])


def ned_velocity(u: float, v: float, w: float, phi: float, theta: float, psi: float) -> np.ndarray:
    """Body velocity -> north, east, down: the transpose of ``observation.body_velocity``."""
    cphi, sphi, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array([
        cth * cpsi * u + (sphi * sth * cpsi - cphi * spsi) * v + (cphi * sth * cpsi + sphi * spsi) * w,
        cth * spsi * u + (sphi * sth * spsi + cphi * cpsi) * v + (cphi * sth * spsi - sphi * cpsi) * w,
        -sth * u + sphi * cth * v + cphi * cth * w,
    ])
