"""The stabilised flight mode's inner loops (ArduPlane FBWA, PX4 Stabilized): the law, its gains, and
where it runs.

In the stabilised mode the pilot's four controls (``sitl.fdm.Controls``) are targets, not
surfaces:

* roll target   = ``aileron_norm`` x ``roll_limit_deg`` (+ = right wing down);
* pitch target  = -``elevator_norm`` x ``pitch_limit_deg`` (+1 is stick forward: nose down),
  above the horizon, not above the trim (neutral stick holds the nose on the horizon);
* ``throttle_norm`` passes through;
* ``rudder_norm`` is added to a turn coordinator / yaw damper that drives the sideslip to zero.

The loops (gains per radian, per radian/second, at the reference dynamic pressure; scaled by
``reference_qbar_pa / qbar`` since a surface's moment goes with the dynamic pressure):

* roll:  aileron  = k (P e_phi - D p) + int(k I e_phi)
* pitch: elevator = -(k (P e_theta - D (q - q_turn)) + int(k I e_theta)), q_turn = g sin^2(phi) / (V cos(phi)):
  the pitch rate of a level turn is not damped away
* yaw:   rudder   = rudder_norm + k (B beta - R (r - r_turn)), r_turn = g sin(phi) / V

Where they run: inside JSBSim, at every frame (120 Hz, as an autopilot's loops run at sensor
rate), as the system ``aircraft/systems/stabilised.xml`` that each aircraft's XML includes
before its ``<flight_control>``; :class:`JsbsimLoops` engages it, writes the gains into it and
the pilot's targets at each step, so the frames of a control period run without Python between
them. ``sitl.world.World`` flies it in its stabilised mode; the SITL vehicle flies a World, so
training and the wire fly the same loops. :class:`Stabiliser` is the same law in Python, one
frame at a time (:func:`fly_reference`): the reference the JSBSim system is tested against
(``tests/sitl/test_stabilised_fcs.py``) and the baseline of ``bench/learning_throughput.py``.

The limits and gains are the aircraft's: ``stabilised.toml`` beside its JSBSim XML
(``aircraft/uav_type1/stabilised.toml``) -- the one place they are written -- because they belong
to the airframe as its XML does (a user's own aircraft folder brings its own), and ship with it
as package data. An aircraft without one, or whose XML does not include the system, has no
stabilised mode (:class:`StabilisedModeUnavailable`).
"""
from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from .errors import StabilisedModeUnavailable, StabiliserConfigError
from .fdm import Controls, FlightDynamics, check_controls, resolve_aircraft
from .state import LoopSample

CONFIG_FILE = "stabilised.toml"
SYSTEM_INCLUDE = '<system file="../systems/stabilised"/>'  # what an aircraft XML includes (aircraft/systems/)
G_MPS2 = 9.80665
_COS_PHI_MIN = 0.3  # the level-turn pitch rate is bounded beyond ~73 deg of bank


@dataclass(frozen=True)
class StabiliserGains:
    """An aircraft's stabilised-mode limits and inner-loop gains (every field is in its stabilised.toml)."""

    roll_limit_deg: float  # aileron_norm +-1 asks for this bank
    pitch_limit_deg: float  # elevator_norm -+1 asks for this pitch above / below the horizon
    reference_qbar_pa: float  # the dynamic pressure the gains are tuned at; others scale by ref / qbar
    gain_scale_min: float  # bounds of that scale (fast and low / slow and high)
    gain_scale_max: float
    roll_p: float  # aileron per rad of bank error
    roll_i_per_s: float  # aileron per rad*s of bank error
    roll_rate_d: float  # aileron per rad/s of roll rate
    roll_i_max: float  # the roll integrator's bound (aileron)
    pitch_p: float  # elevator per rad of pitch error
    pitch_i_per_s: float
    pitch_rate_d: float  # elevator per rad/s of pitch rate (beyond a level turn's)
    pitch_i_max: float  # the pitch integrator's bound (elevator)
    sideslip_p: float  # rudder per rad of sideslip
    yaw_rate_d: float  # rudder per rad/s of yaw rate (beyond a coordinated turn's)

    def validate(self, where: str) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise StabiliserConfigError(f"{where}: {f.name} = {value!r}: expected a finite number")
            if value < 0:
                raise StabiliserConfigError(f"{where}: {f.name} = {value!r}: expected >= 0")
        if not 0 < self.roll_limit_deg <= 80 or not 0 < self.pitch_limit_deg <= 45:
            raise StabiliserConfigError(f"{where}: roll_limit_deg = {self.roll_limit_deg!r}, pitch_limit_deg = "
                                        f"{self.pitch_limit_deg!r}: expected (0, 80] and (0, 45] deg")
        if not 0 < self.gain_scale_min <= 1 <= self.gain_scale_max or not self.reference_qbar_pa > 0:
            raise StabiliserConfigError(f"{where}: expected reference_qbar_pa > 0 and gain_scale_min <= 1 <= "
                                        f"gain_scale_max, got {self.reference_qbar_pa!r}, {self.gain_scale_min!r}, "
                                        f"{self.gain_scale_max!r}")


def config_path(aircraft: str) -> Path:
    """Where aircraft ``aircraft``'s (a name or an XML path) stabilised.toml is: beside its XML."""
    return resolve_aircraft(aircraft).parent / CONFIG_FILE


def has_stabilised_mode(aircraft: str) -> bool:
    """True when the aircraft has a stabilised.toml (its limits and gains)."""
    return config_path(aircraft).is_file()


def load_gains(aircraft: str) -> StabiliserGains:
    """The limits and gains of ``aircraft`` (name or XML path), read and checked from its stabilised.toml."""
    path = config_path(aircraft)
    if not path.is_file():
        name = Path(aircraft).stem if aircraft.endswith(".xml") else aircraft
        raise StabilisedModeUnavailable(f"aircraft {name!r} has no stabilised mode: expected its limits and gains "
                                        f"in {path} (start from uav_type1's {CONFIG_FILE}, then tune it)")
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise StabiliserConfigError(f"cannot read {path}: {exc}") from exc
    table = {k: v for section in data.values() if isinstance(section, dict) for k, v in section.items()}
    table.update({k: v for k, v in data.items() if not isinstance(v, dict)})
    known = [f.name for f in fields(StabiliserGains)]
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise StabiliserConfigError(f"{path}: unknown field {key!r}.{hint} Expected {', '.join(known)}")
    missing = [k for k in known if k not in table]
    if missing:
        raise StabiliserConfigError(f"{path}: missing {', '.join(missing)} (every limit and gain is written out)")
    gains = StabiliserGains(**table)
    gains.validate(str(path))
    return gains


class Stabiliser:
    """The inner loops of one aircraft; ``deflections`` (or ``surfaces``) once per JSBSim frame of ``frame_s``."""

    def __init__(self, gains: StabiliserGains, frame_s: float):
        self.gains, self.frame_s = gains, frame_s
        self._roll_limit_rad = math.radians(gains.roll_limit_deg)
        self._pitch_limit_rad = math.radians(gains.pitch_limit_deg)
        g = gains  # the per-frame law reads these as one tuple: it runs 120 times a second of flight
        self._law = (g.reference_qbar_pa, g.gain_scale_min, g.gain_scale_max, g.roll_p, g.roll_rate_d,
                     g.roll_i_per_s * frame_s, g.roll_i_max, g.pitch_p, g.pitch_rate_d, g.pitch_i_per_s * frame_s,
                     g.pitch_i_max, g.sideslip_p, g.yaw_rate_d)
        self.reset()

    def reset(self) -> None:
        """Forget the integrators: a new flight, or the mode just engaged."""
        self._i_roll = 0.0
        self._i_pitch = 0.0

    def targets_rad(self, pilot: Controls) -> tuple[float, float]:
        """(roll, pitch) targets of the pilot's stick, rad: + right wing down, + nose up."""
        return (_clip1(pilot.aileron_norm) * self._roll_limit_rad,
                -_clip1(pilot.elevator_norm) * self._pitch_limit_rad)

    def surfaces(self, pilot: Controls, s: LoopSample) -> Controls:
        """The controls for the next frame: the pilot's targets flown from sample ``s``, throttle through."""
        aileron, elevator, rudder = self.deflections(pilot, s)
        return Controls(aileron_norm=aileron, elevator_norm=elevator, rudder_norm=rudder,
                        throttle_norm=pilot.throttle_norm)

    def deflections(self, pilot: Controls, s: LoopSample) -> tuple[float, float, float]:
        """(aileron, elevator, rudder) for the next frame, each in [-1, 1] (``sitl.fdm.Controls``' signs):
        the pilot's targets flown from sample ``s``. Advances the integrators by one frame."""
        (qbar_ref, scale_min, scale_max, roll_p, roll_d, roll_i_dt, roll_i_max, pitch_p, pitch_d, pitch_i_dt,
         pitch_i_max, beta_p, yaw_d) = self._law
        phi_target, theta_target = self.targets_rad(pilot)
        k = min(scale_max, max(scale_min, qbar_ref / max(s.qbar_pa, 1.0)))
        speed = max(s.tas_mps, 1.0)
        sin_phi, cos_phi = math.sin(s.phi_rad), math.cos(s.phi_rad)
        # roll: bank error, roll rate damped, integrated (signs: sitl.fdm.Controls, +1 stick right)
        e_phi = phi_target - s.phi_rad
        aileron = k * (roll_p * e_phi - roll_d * s.p_rps) + self._i_roll
        self._i_roll = _integrate(self._i_roll, k * roll_i_dt * e_phi, aileron, roll_i_max)
        # pitch: +elevator is nose down, so the law is negated; a level turn's pitch rate is not damped
        e_theta = theta_target - s.theta_rad
        q_turn = G_MPS2 * sin_phi * sin_phi / (speed * max(cos_phi, _COS_PHI_MIN))
        nose_up = k * (pitch_p * e_theta - pitch_d * (s.q_rps - q_turn)) + self._i_pitch
        self._i_pitch = _integrate(self._i_pitch, k * pitch_i_dt * e_theta, nose_up, pitch_i_max)
        # yaw: sideslip to zero (beta > 0: nose left of the wind -> right pedal), yaw rate damped
        # about a coordinated turn's; the pilot's pedal on top
        rudder = pilot.rudder_norm + k * (beta_p * s.beta_rad - yaw_d * (s.r_rps - G_MPS2 * sin_phi / speed))
        return _clip1(aileron), _clip1(-nose_up), _clip1(rudder)


def _clip1(x: float) -> float:
    return -1.0 if x < -1.0 else 1.0 if x > 1.0 else x


def _integrate(state: float, increment: float, command: float, limit: float) -> float:
    """The integrator after one frame, bounded to +-limit; frozen while the surface is saturated in
    the increment's direction (clamping anti-windup: a long step must not wind it up)."""
    if abs(command) >= 1.0 and command * increment > 0:
        return state
    return min(limit, max(-limit, state + increment))


# --------------------------------------------------------------------------- inside JSBSim
_ENGAGED = "fcs/stabilised/engaged"
_TARGETS = ("fcs/stabilised/roll-target-rad", "fcs/stabilised/pitch-target-rad", "fcs/stabilised/yaw-cmd-norm")
_INTEGRATORS = ("fcs/stabilised/roll-integrator", "fcs/stabilised/pitch-integrator")
# the latched sample of the frame before <- the property it copies
_SAMPLE = (("fcs/stabilised/sample/phi-rad", "attitude/phi-rad"),
           ("fcs/stabilised/sample/theta-rad", "attitude/theta-rad"),
           ("fcs/stabilised/sample/p-rad_sec", "velocities/p-rad_sec"),
           ("fcs/stabilised/sample/q-rad_sec", "velocities/q-rad_sec"),
           ("fcs/stabilised/sample/r-rad_sec", "velocities/r-rad_sec"))


def _system_gains(g: StabiliserGains, frame_s: float) -> dict[str, float]:
    """The system's gain properties (aircraft/systems/stabilised.xml) from the aircraft's gains."""
    return {"reference-qbar-pa": g.reference_qbar_pa, "scale-min": g.gain_scale_min, "scale-max": g.gain_scale_max,
            "roll-p": g.roll_p, "roll-i-per-frame": g.roll_i_per_s * frame_s, "roll-rate-d": g.roll_rate_d,
            "roll-i-max": g.roll_i_max, "pitch-p": g.pitch_p, "pitch-i-per-frame": g.pitch_i_per_s * frame_s,
            "pitch-rate-d": g.pitch_rate_d, "pitch-i-max": g.pitch_i_max, "sideslip-p": g.sideslip_p,
            "yaw-rate-d": g.yaw_rate_d}


class JsbsimLoops:
    """The stabilised mode of one loaded aircraft, flown by JSBSim's FCS (aircraft/systems/stabilised.xml).

    ``engage`` when the mode starts (a new flight in it, or a change of mode: the integrators start
    from zero), ``hold(pilot)`` once per control period, ``disengage`` for manual mode and before a
    trim; the frames between run inside JSBSim.
    """

    def __init__(self, fdm: FlightDynamics, gains: StabiliserGains | None = None):
        if fdm.node(_ENGAGED) is None:
            raise StabilisedModeUnavailable(
                f"aircraft {fdm.aircraft!r} has a {CONFIG_FILE} but its XML ({fdm.aircraft_xml}) does not include "
                f"the stabilised system: add {SYSTEM_INCLUDE} before its <flight_control> (the folder "
                "aircraft/systems/ beside the aircraft's folder, as modpilot's own aircraft have it)")
        self.fdm = fdm
        self.gains = gains or load_gains(fdm.aircraft_xml)
        self._engaged = fdm.node(_ENGAGED)
        self._targets = [fdm.node(p) for p in _TARGETS]
        self._integrators = [fdm.node(p) for p in _INTEGRATORS]
        self._sample = [(fdm.node(latch), fdm.node(source)) for latch, source in _SAMPLE]
        self._targets_rad = Stabiliser(self.gains, 1.0 / fdm.frame_rate_hz).targets_rad  # the stick -> targets map
        self._gains = [(fdm.node(f"fcs/stabilised/gain/{name}"), value)
                       for name, value in _system_gains(self.gains, 1.0 / fdm.frame_rate_hz).items()]

    @property
    def engaged(self) -> bool:
        return self._engaged.get_double_value() != 0.0

    def engage(self) -> None:
        """Start the loops from the state now: the gains written (JSBSim resets a system's declared
        properties at every reset), integrators at zero, the sample the current frame's."""
        for node, value in self._gains:
            node.set_double_value(value)
        for integrator in self._integrators:
            integrator.set_double_value(0.0)
        for latch, source in self._sample:
            latch.set_double_value(source.get_double_value())
        self._engaged.set_double_value(1.0)

    def disengage(self) -> None:
        """Manual mode (or a trim): the pilot's controls go to the surfaces untouched."""
        self._engaged.set_double_value(0.0)

    def hold(self, pilot: Controls) -> None:
        """The pilot's targets for the next frames (NaN is an error: it would fly full deflection), the
        throttle through (clipped to [0, 1])."""
        check_controls(pilot)
        roll, pitch, yaw = self._targets
        roll_rad, pitch_rad = self._targets_rad(pilot)  # constant over the period: once, here
        roll.set_double_value(roll_rad)
        pitch.set_double_value(pitch_rad)
        yaw.set_double_value(pilot.rudder_norm)
        self.fdm.hold_throttle(pilot.throttle_norm)

    def integrators(self) -> tuple[float, float]:
        """(roll, pitch) integrator states: aileron, nose-up elevator."""
        return tuple(node.get_double_value() for node in self._integrators)


def fly_reference(fdm: FlightDynamics, loops: Stabiliser, pilot: Controls, frames: int) -> None:
    """``frames`` frames of the reference: :class:`Stabiliser` in Python between JSBSim frames (the
    loops as they ran before they moved into JSBSim), with the JSBSim system disengaged."""
    fdm.hold(pilot)  # the throttle, and the checks
    for _ in range(frames):
        fdm.hold_surfaces(*loops.deflections(pilot, fdm.loop_sample()))
        fdm.run(1)
