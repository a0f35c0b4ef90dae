"""Feature sets: what a learned module's network sees, computed from the observation on board.

A learned module (``companion.learned``) does not read the paper's 100-value observation
directly. Its contract names a feature set, and the feature set turns each decision's
observation -- the same telemetry every pilot gets (``companion.observation``) -- into the
network's input by *state estimation only*: no aim point, no speed schedule, no control loop
of the guidance law is in it.

``ego-v1`` (the one set so far) is egocentric: the geometry and the target's estimated
motion in the own-ship's heading frame (x forward along the heading, y to the right), so
that one skill serves every compass direction -- the paper's observation is north-aligned,
and a network would have to learn the same pursuit at every heading. It holds:

* own attitude, rates, angle of attack, sideslip, flight-path angle, speed, altitude and the
  dynamic pressure against the reference flight (what the surfaces can do);
* the target in the heading frame: where it is (signed log of the metres, for precision near
  and reach far), how far, the bearing and elevation to it, its velocity, course, aspect;
* the target's motion from ``companion.estimation.TargetTrack`` (a least-squares fit of its
  last 6 s of positions): speed, turn rate, climb rate; the closure rate and the line-of-
  sight rate;
* the pilot's own last ``ACTION_HISTORY`` actions (a memory of what it commanded: the
  integrators of a classical loop are what this replaces) and the trim throttle it was
  handed at reset.

``ego-v2`` adds a longer memory, for manoeuvres that a decision of the last second cannot
explain (which side of the target a go-around passes, a long speed trade): exponential
moving averages of the pilot's own actions over ``MEMORY_S`` (5 s and 30 s) and of the
bearing and aspect it saw over 20 s.

``ego-v3`` adds the geometry in the *target's* frame, where the approach's manoeuvres are
defined (arrive on its tail, go around it when seen from beside or ahead): where the UAV is
behind / right of the target (signed logarithms and linear), its own course against the
target's, the relative velocity in the target's frame, and the aspect counted on continuously
past +-180 deg since the flight began (which way round the UAV has come: the wrapped aspect
jumps at the target's nose).

Names, units and scales are the ``EGO_V1`` / ``EGO_V2`` / ``EGO_V3`` tables; the scales only bring values near 1 (the
network also normalises its input by the mean and spread of its training data).

Every set knows its *mirror image* (``mirror``: +1 or -1 per feature). Reflect the world in
the vertical plane through the own-ship's heading -- a right turn becomes a left turn, a
target on the right one on the left -- and each feature either keeps its value or changes
sign (``LATERAL``: roll, roll and yaw rate, sideslip, everything to the right, the sines of
the bearing / course / aspect, the turn and line-of-sight rates, the stick x and the rudder
of the action memory). For aircraft and laws that are left-right symmetric, the mirrored
state's right action is the mirrored action (``companion.action.ACTION_MIRROR``): DAgger's
``--dagger-mirror`` adds that image of every labelled state to its data.
"""
from __future__ import annotations

import difflib
import math
from collections import deque

import numpy as np

from .estimation import Picture, TargetTrack, course
from .geometry import wrap_pi

TRACK_WINDOW_S = 6.0  # the target's track fit, as the guidance law's (companion.guidance_gains)
ACTION_HISTORY = 3
REFERENCE_SPEED_MPS = 152.4  # 500 ft/s, the paper's start
ISA_LAPSE = 2.2558e-5  # 1/m: troposphere density ratio (1 - ISA_LAPSE h) ** ISA_EXPONENT
ISA_EXPONENT = 4.2559
REFERENCE_DENSITY_RATIO = (1.0 - ISA_LAPSE * 7620.0) ** ISA_EXPONENT  # 25,000 ft

# name, unit (the value before scaling), scale
EGO_V1 = (
    ("theta", "rad", 0.2), ("phi", "rad", 0.5),
    ("p", "rad/s", 0.2), ("q", "rad/s", 0.1), ("r", "rad/s", 0.1),
    ("alpha", "rad", 0.1), ("beta", "rad", 0.05), ("gamma", "rad", 0.1),
    ("speed", "m/s", 150.0), ("climb", "m/s", 20.0), ("alt", "m", 10e3), ("log_q_ratio", "1", 1.0),
    ("fwd_log", "signed ln(1 + |m| / 100 m)", 5.0), ("right_log", "signed ln(1 + |m| / 100 m)", 5.0),
    ("up_log", "signed ln(1 + |m| / 10 m)", 4.0), ("fwd", "m", 10e3), ("right", "m", 10e3), ("up", "m", 1e3),
    ("range_log", "ln(D / 1 km)", 2.0),
    ("bearing_sin", "1", 1.0), ("bearing_cos", "1", 1.0), ("elevation_minus_theta", "rad", 0.2),
    ("tgt_vfwd", "m/s", 150.0), ("tgt_vright", "m/s", 150.0), ("tgt_speed", "m/s", 150.0),
    ("tgt_course_sin", "1", 1.0), ("tgt_course_cos", "1", 1.0),
    ("aspect_sin", "1", 1.0), ("aspect_cos", "1", 1.0),
    ("tgt_turn", "rad/s", 0.05), ("tgt_climb", "m/s", 10.0),
    ("closure", "m/s", 50.0), ("los_rate", "rad/s", 0.02), ("speed_surplus", "m/s", 50.0),
    ("trim_throttle", "1", 1.0), ("track_full", "1", 1.0),
) + tuple((f"{axis}_{k}", "1", 1.0) for k in range(1, ACTION_HISTORY + 1) for axis in ("s_x", "s_y", "tau", "rho"))


MEMORY_S = (5.0, 30.0)  # ego-v2: time constants of the action averages
GEOMETRY_MEMORY_S = 20.0  # ego-v2: time constant of the bearing / aspect averages
EGO_V2 = EGO_V1 + tuple((f"{axis}_avg{int(t)}s", "1", 1.0) for t in MEMORY_S
                        for axis in ("s_x", "s_y", "tau", "rho")) + (
    ("bearing_sin_avg", "1", 1.0), ("aspect_sin_avg", "1", 1.0), ("aspect_cos_avg", "1", 1.0))
EGO_V3 = EGO_V2 + (
    ("behind_log", "signed ln(1 + |m| / 100 m)", 5.0), ("beside_log", "signed ln(1 + |m| / 100 m)", 5.0),
    ("behind", "m", 10e3), ("beside", "m", 10e3),
    ("course_vs_target_sin", "1", 1.0), ("course_vs_target_cos", "1", 1.0),
    ("rel_v_behind", "m/s", 150.0), ("rel_v_beside", "m/s", 150.0),
    ("aspect_unwrapped", "rad", math.pi))


# the features that change sign in the left-right mirror image (all others keep their value)
LATERAL = frozenset({
    "phi", "p", "r", "beta", "right_log", "right", "bearing_sin", "tgt_vright", "tgt_course_sin", "aspect_sin",
    "tgt_turn", "los_rate",
    *(f"{axis}_{k}" for k in range(1, ACTION_HISTORY + 1) for axis in ("s_x", "rho")),
    *(f"{axis}_avg{int(t)}s" for t in MEMORY_S for axis in ("s_x", "rho")), "bearing_sin_avg", "aspect_sin_avg",
    "beside_log", "beside", "course_vs_target_sin", "rel_v_beside", "aspect_unwrapped",
})


def mirror_signs(table) -> np.ndarray:
    """+1 / -1 per feature of ``table``: its sign in the left-right mirror image (``LATERAL``)."""
    return np.array([-1.0 if name in LATERAL else 1.0 for name, _, _ in table])


class FeatureError(ValueError):
    """An unknown feature set, or features asked of the wrong observation."""


def _slog(x: float, unit_m: float) -> float:
    return math.copysign(math.log1p(abs(x) / unit_m), x)


def _density_ratio(alt_m: float) -> float:
    return (1.0 - ISA_LAPSE * min(alt_m, 11000.0)) ** ISA_EXPONENT


class EgoFeatures:
    """``ego-v1``: one decision's features; keeps the target's track and the last actions."""

    name = "ego-v1"
    table = EGO_V1
    size = len(EGO_V1)
    scales = np.array([s for _, _, s in EGO_V1])
    mirror = mirror_signs(EGO_V1)

    def __init_subclass__(cls, **kwargs):  # a feature set names its table; its size, scales and mirror follow
        super().__init_subclass__(**kwargs)
        cls.size, cls.scales = len(cls.table), np.array([s for _, _, s in cls.table])
        cls.mirror = mirror_signs(cls.table)

    def __init__(self, agent_step_s: float = 0.2):
        self.step_s = agent_step_s
        self._track = TargetTrack(TRACK_WINDOW_S, agent_step_s)
        self.reset()

    def reset(self, trim_throttle: float = 0.7) -> None:
        """A new flight, or the module became active: no track, the last actions neutral at ``trim_throttle``."""
        self._track.reset()
        self.trim_throttle = float(trim_throttle)
        neutral = np.array([0.0, 0.0, self.trim_throttle, 0.0])
        self._actions: deque[np.ndarray] = deque([neutral] * ACTION_HISTORY, maxlen=ACTION_HISTORY)

    def record(self, action: np.ndarray) -> None:
        """The action that was flown this decision (the next decision's memory)."""
        self._actions.append(np.asarray(action, dtype=np.float64)[:4])

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        pic = Picture(observation, self._track)
        c, s = math.cos(pic.psi), math.sin(pic.psi)

        def ego(v) -> tuple[float, float]:  # (north, east) -> (forward, right) in the heading frame
            return v[0] * c + v[1] * s, -v[0] * s + v[1] * c

        fwd, right = ego(pic.rel)
        up = float(pic.rel[2])
        range_h = max(1.0, math.hypot(fwd, right))
        distance = max(1.0, pic.distance)
        bearing = math.atan2(right, fwd)
        elevation = math.atan2(up, range_h)
        tvf, tvr = ego(pic.target_vel)
        tgt_speed = math.hypot(tvf, tvr)
        known = tgt_speed >= 1.0  # the track has at least two points
        tgt_course = math.atan2(tvr, tvf) if known else 0.0
        course_t = course(pic.target_vel) if known else pic.psi
        aspect = wrap_pi(course(-pic.rel[:2]) - course_t - math.pi)  # + = clockwise from its tail
        self._picture = (pic, course_t, aspect)  # for the feature sets built on this one
        rel_vel = np.array([tvf - ego(pic.vel)[0], tvr - ego(pic.vel)[1]])
        rel_h = np.array([fwd, right])
        closure = -float(rel_h @ rel_vel) / range_h
        los_rate = float(rel_h[0] * rel_vel[1] - rel_h[1] * rel_vel[0]) / (range_h * range_h)
        q_ratio = _density_ratio(pic.alt) * pic.speed ** 2 / (REFERENCE_DENSITY_RATIO * REFERENCE_SPEED_MPS ** 2)
        values = [
            pic.theta, pic.phi, pic.p, pic.q, pic.r, pic.alpha, pic.beta, pic.gamma,
            pic.speed, -pic.vel[2], pic.alt, math.log(max(q_ratio, 1e-3)),
            _slog(fwd, 100.0), _slog(right, 100.0), _slog(up, 10.0), fwd, right, up,
            math.log(distance / 1000.0),
            math.sin(bearing), math.cos(bearing), elevation - pic.theta,
            tvf, tvr, tgt_speed, math.sin(tgt_course), math.cos(tgt_course),
            math.sin(aspect), math.cos(aspect),
            pic.target_rate, pic.target_climb, closure, los_rate, pic.speed - tgt_speed,
            self.trim_throttle, len(self._track.points) / self._track.points.maxlen,
        ]
        for action in reversed(self._actions):  # the latest first
            values.extend(action)
        return np.asarray(values, dtype=np.float64) / EgoFeatures.scales


class EgoMemoryFeatures(EgoFeatures):
    """``ego-v2``: ``ego-v1`` and moving averages of the own actions and of the bearing / aspect seen."""

    name = "ego-v2"
    table = EGO_V2

    def reset(self, trim_throttle: float = 0.7) -> None:
        super().reset(trim_throttle)
        self._action_avg = [np.array([0.0, 0.0, self.trim_throttle, 0.0]) for _ in MEMORY_S]
        self._geometry_avg: np.ndarray | None = None

    def record(self, action: np.ndarray) -> None:
        super().record(action)
        for k, tau_s in enumerate(MEMORY_S):
            self._action_avg[k] += (self._actions[-1] - self._action_avg[k]) * min(1.0, self.step_s / tau_s)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        base = super().__call__(observation)
        names = _NAMES_V1
        now = base[[names["bearing_sin"], names["aspect_sin"], names["aspect_cos"]]]  # scale 1
        if self._geometry_avg is None:
            self._geometry_avg = now.copy()
        else:
            self._geometry_avg += (now - self._geometry_avg) * min(1.0, self.step_s / GEOMETRY_MEMORY_S)
        return np.concatenate([base, *self._action_avg, self._geometry_avg])


class EgoTargetFrameFeatures(EgoMemoryFeatures):
    """``ego-v3``: ``ego-v2`` and the geometry in the target's frame, the aspect unwrapped."""

    name = "ego-v3"
    table = EGO_V3

    def reset(self, trim_throttle: float = 0.7) -> None:
        super().reset(trim_throttle)
        self._aspect_unwrapped: float | None = None
        self._aspect_last = 0.0

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        base = super().__call__(observation)
        pic, course_t, aspect = self._picture
        c, s = math.cos(course_t), math.sin(course_t)

        def target_frame(v) -> tuple[float, float]:  # (north, east) -> (behind, right of) the target
            return -(v[0] * c + v[1] * s), -v[0] * s + v[1] * c

        behind, beside = target_frame(-pic.rel[:2])  # the UAV's place seen from the target
        rel_v = target_frame(pic.vel[:2] - pic.target_vel)  # + behind: falling back; + beside: moving right
        heading_vs = wrap_pi(pic.psi - course_t)
        if self._aspect_unwrapped is None:
            self._aspect_unwrapped = aspect
        else:  # count on across +-180 deg: the change since the last decision, wrapped
            self._aspect_unwrapped += wrap_pi(aspect - self._aspect_last)
        self._aspect_last = aspect
        extra = np.array([_slog(behind, 100.0), _slog(beside, 100.0), behind, beside,
                          math.sin(heading_vs), math.cos(heading_vs), rel_v[0], rel_v[1], self._aspect_unwrapped])
        return np.concatenate([base, extra / EgoTargetFrameFeatures.scales[len(EGO_V2):]])


_NAMES_V1 = {name: i for i, (name, _, _) in enumerate(EGO_V1)}
FEATURE_SETS = {cls.name: cls for cls in (EgoFeatures, EgoMemoryFeatures, EgoTargetFrameFeatures)}


def make_features(name: str, agent_step_s: float = 0.2):
    """The feature set ``name`` (a contract's ``features``), ready for a flight."""
    if name not in FEATURE_SETS:
        close = difflib.get_close_matches(str(name), FEATURE_SETS, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise FeatureError(f"unknown feature set {name!r}.{hint} Expected one of {sorted(FEATURE_SETS)}")
    return FEATURE_SETS[name](agent_step_s)
