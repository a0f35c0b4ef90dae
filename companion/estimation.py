"""What the guidance law reads from the observation: own state and the target's motion, SI.

Only the 100-value observation of ``companion.observation`` (5 stacked frames, scaled) --
what the networks see, what the telemetry carries; never the simulator's state. The
target's position is the own position + (d^x, d^y, d^z) in every frame. :class:`TargetTrack`
keeps those positions beyond the stack's 5 frames (one agent step apart) and fits them
with a quadratic in time: its slope is the target's velocity now, its curvature the
turn rate -- a least-squares fit over seconds, so that a noisy report (ADS-B, a lossy link)
does not become a noisy turn rate. The own velocity comes from the body velocities u, v, w (ground-referenced:
``companion.observation`` derives them from the NED velocity) turned back to NED.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from .observation import HISTORY, INDEX, SCALES, STATE_SIZE

_XY = [INDEX["x"], INDEX["y"]]  # what a handover shifts (companion.observation: the reference point)
_NOT_XY = [i for i in range(STATE_SIZE) if i not in _XY]


def _target_position(frame: np.ndarray) -> np.ndarray:
    """The target's (north, east, up) in one unscaled frame: own position + the offset to it."""
    return frame[[INDEX["x"], INDEX["y"], INDEX["z"]]] + frame[[INDEX["dx"], INDEX["dy"], INDEX["dz"]]]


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
        if previous is not None and np.allclose(frames[:-1, _NOT_XY], previous[1:, _NOT_XY], rtol=1e-6, atol=1e-6):
            shifts = frames[:-1, _XY] - previous[1:, _XY]
            if np.ptp(shifts, axis=0).max() < 1.0:  # one constant shift (usually none)
                shift = np.append(shifts.mean(axis=0), 0.0)
                for k, point in enumerate(self.points):
                    self.points[k] = point + shift
                self.points.append(_target_position(frames[-1]))
                return
        distinct = 1  # frames after a reset repeat the first one: only the distinct tail is history
        while distinct < HISTORY and not np.array_equal(frames[-distinct], frames[-distinct - 1]):
            distinct += 1
        self.points.clear()
        self.points.extend(_target_position(f) for f in frames[-distinct:])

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


class Picture:
    """One decision's picture, SI (rad, m, m/s), from the stacked observation.

    Own: ``psi theta phi`` attitude, ``p q r`` body rates, ``alt`` altitude, ``speed`` (ground),
    ``alpha beta`` (from the ground-referenced body velocity: in level flight alpha is the
    pitch attitude, whatever the wind), ``vel`` NED velocity, ``gamma`` flight-path angle.
    Geometry: ``rel`` own -> target (north, east, up), ``distance`` D. Target (from ``track``,
    updated here): ``target_vel`` (north, east), ``target_rate`` turn rate (+ right),
    ``target_climb``; all zero until there is history (the first step of a flight).
    """

    def __init__(self, observation: np.ndarray, track: TargetTrack):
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
