"""The observation: the paper's 20-value state (S_basic 12 + S_relative 8) and its 5-step stack.

One definition, used by the training env (from ``sitl`` state) and by the companion (from
MAVLink telemetry). It is built only from what telemetry carries for both aircraft:
position (lat, lon, alt), NED velocity, attitude and body rates; the body velocities
u, v, w are derived from NED velocity and attitude here, for both sides alike.

Layout version 1 (index: value / scale, clipped to +-CLIP):

====  =================================  ==============  =======
 idx  value                              unit            scale
====  =================================  ==============  =======
  0   x: north of the reference point    m               50 km
  1   y: east of the reference point     m               50 km
  2   z: altitude above MSL              m               10 km
  3   psi: heading, wrapped to [-pi, pi) rad             pi
  4   theta: pitch                       rad             pi/2
  5   phi: roll                          rad             pi
  6   u: body velocity forward           m/s             200
  7   v: body velocity right             m/s             50
  8   w: body velocity down              m/s             50
  9   p: roll rate                       rad/s           1
 10   q: pitch rate                      rad/s           1
 11   r: yaw rate                        rad/s           1
 12   d^x: target north of the UAV       m               10 km
 13   d^y: target east of the UAV        m               10 km
 14   d^z: target above the UAV          m               1 km
 15   p^t - theta (wrapped)              rad             pi/2
 16   h^t - psi (wrapped)                rad             pi
 17   D                                  m               10 km
 18   AA                                 rad             pi
 19   HCA                                rad             pi
====  =================================  ==============  =======

p^t and h^t enter relative to the UAV's own pitch and heading -- exactly the differences
the rewards and success conditions use -- so that the input stays continuous across north.

The reference point of x and y is where the current module's mission began: the start
of the flight for the first module, the UAV's position at the handover for the next one
(``ObservationStack.move_reference`` shifts the history with it). A module trained on
Mission 2 alone always began at its reference point; without the move it would meet x
of 60 km and more after Module #1's approach, values it never saw in training.
The stack holds the last ``HISTORY`` observations, oldest first (5 x 20 = 100 inputs).
"""
from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from .geometry import Geometry, ned_offset_m, wrap_pi

OBSERVATION_VERSION = 1
STATE_SIZE = 20
HISTORY = 5
OBSERVATION_SIZE = STATE_SIZE * HISTORY
CLIP = 10.0

NAMES = ("x", "y", "z", "psi", "theta", "phi", "u", "v", "w", "p", "q", "r",
         "dx", "dy", "dz", "pt_minus_theta", "ht_minus_psi", "D", "AA", "HCA")
SCALES = np.array([50e3, 50e3, 10e3, math.pi, math.pi / 2, math.pi, 200.0, 50.0, 50.0, 1.0, 1.0, 1.0,
                   10e3, 10e3, 1e3, math.pi / 2, math.pi, 10e3, math.pi, math.pi])
INDEX = {name: i for i, name in enumerate(NAMES)}


class Telemetry(Protocol):
    """What the observation needs of the own-ship (``sitl.AircraftState`` has these)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    p_rps: float
    q_rps: float
    r_rps: float


def body_velocity(vn: float, ve: float, vd: float, phi: float, theta: float, psi: float):
    """NED velocity -> body axes (u forward, v right, w down): the 3-2-1 Euler rotation."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    u = cth * cpsi * vn + cth * spsi * ve - sth * vd
    v = (sphi * sth * cpsi - cphi * spsi) * vn + (sphi * sth * spsi + cphi * cpsi) * ve + sphi * cth * vd
    w = (cphi * sth * cpsi + sphi * spsi) * vn + (cphi * sth * spsi - sphi * cpsi) * ve + cphi * cth * vd
    return u, v, w


def state_vector(own: Telemetry, geometry: Geometry, ref_lat_deg: float, ref_lon_deg: float) -> np.ndarray:
    """The 20 scaled values of one time step (layout version 1)."""
    north, east, _ = ned_offset_m(ref_lat_deg, ref_lon_deg, own.alt_m, own.lat_deg, own.lon_deg, own.alt_m)
    u, v, w = body_velocity(own.vn_mps, own.ve_mps, own.vd_mps, own.phi_rad, own.theta_rad, own.psi_rad)
    raw = np.array([
        north, east, own.alt_m,
        wrap_pi(own.psi_rad), own.theta_rad, own.phi_rad,
        u, v, w, own.p_rps, own.q_rps, own.r_rps,
        geometry.dx_m, geometry.dy_m, geometry.dz_m,
        wrap_pi(geometry.pitch_to_target_rad - own.theta_rad),
        wrap_pi(geometry.heading_to_target_rad - own.psi_rad),
        geometry.distance_m, geometry.aspect_angle_rad, geometry.heading_cross_angle_rad,
    ])
    raw /= SCALES
    return np.minimum(np.maximum(raw, -CLIP, out=raw), CLIP, out=raw)  # np.clip's result, without its overhead


class ObservationStack:
    """The last ``HISTORY`` state vectors, oldest first, as one float32 vector of 100.

    Kept as one (HISTORY, STATE_SIZE) array, shifted by a row at each push (no per-step list or
    concatenation: the env's step pays for this at every agent step)."""

    def __init__(self, history: int = HISTORY):
        self.history = history
        self._frames = np.zeros((history, STATE_SIZE))

    def reset(self, first: np.ndarray) -> np.ndarray:
        """Start a new episode: the history is the first state repeated."""
        self._frames[:] = first
        return self.vector()

    def push(self, state: np.ndarray) -> np.ndarray:
        frames = self._frames
        frames[:-1] = frames[1:]  # overlapping: numpy copies through a buffer
        frames[-1] = state
        return self.vector()

    def move_reference(self, north_m: float, east_m: float) -> np.ndarray:
        """The reference point of x, y moved ``north_m``/``east_m``: every frame in the history
        re-expressed from the new point (what a module handed over to expects)."""
        shift = np.zeros(STATE_SIZE)
        shift[INDEX["x"]], shift[INDEX["y"]] = north_m / SCALES[INDEX["x"]], east_m / SCALES[INDEX["y"]]
        self._frames = np.clip(self._frames - shift, -CLIP, CLIP)
        return self.vector()

    def vector(self) -> np.ndarray:
        return self._frames.astype(np.float32).reshape(-1)
