"""Classical guidance: a pursuit law that flies the missions through the networks' interface.

A guidance module is a folder like a trained one: ``module.json`` (the contract, with
``kind = "guidance"`` and aircraft ``"any"``) and ``guidance.toml`` (the mode and the gains,
with their reasons). Its pilot sees only what a network sees -- the 100-value observation of
``companion.observation``, unscaled with ``SCALES`` -- and answers the same 4-value action
(s_x, s_y, tau, rho) that ``companion.action`` maps to the stick. No simulator state.

The law, outer loops first (the gains: ``companion.guidance_gains``; their reasons and the
measured results: ``docs/guidance.md``):

* estimate (``companion.estimation``): the target's position is own position + (d^x, d^y,
  d^z) in every frame; a least-squares fit of its recent track gives its velocity, turn
  rate and climb rate; over a late link a predictor (gains ``own_lead_s``, ``target_lead_s``)
  moves both aircraft on by their delays.
* aim point: on the target's tail, ``standoff_m`` behind it (shrinking to the target itself
  inside ``pursuit_range_m``); seen from beside or ahead of it, on a circle of
  ``clear_range_m`` around it, swept toward the tail, so that the UAV flies around it.
  Heading rate = K * heading error + the aim point's line-of-sight rate (feed-forward)
  -> bank for a coordinated turn, limited to ``bank_max_deg`` (more for a hard-turning target).
* speed schedule: target speed + k * (range - desired range), never more closure than idle
  can stop before ``stop_range_m`` (this airframe class slows ~0.3 m/s^2 at idle); a surplus
  beyond that is stored as height (a climb of up to ``trade_height_max_m``) and flown off by
  weaving (a heading offset from the line of sight, outside a turning target's turn).
* altitude error -> flight-path angle (+-5 deg) -> pitch (low-passed with ``pitch_filter_s`` where a
  module sets it: a gust moves alpha and the path angle in it); speed error -> throttle.
* inner loops: bank -> aileron, pitch -> elevator (PID, gains scaled by dynamic pressure),
  sideslip and yaw-rate damper -> rudder.

In the stabilised flight mode (a module whose contract says ``flight_mode = "stabilised"``,
e.g. ``modules/baseline/pursuit-track-stabilised``) the law stops at the attitude it wants:
s_x = bank command / the vehicle's roll limit, s_y = -pitch command / its pitch limit
(``[stabilised]`` of guidance.toml: the limits the vehicle maps +-1 to, ``aircraft/*/
stabilised.toml``), throttle as in manual, rudder 0 -- the vehicle's inner loops fly the
attitude and coordinate the turn at the flight model's rate, out of the link's delay.
"""
from __future__ import annotations

import math
import time
import tomllib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from modpilot.mavlink_defs.manual_control import clip

from .contract import Contract, ModuleError, check_contract, module_name, read_contract
from .estimation import Picture, ReportTrack, TargetTrack, course
from .geometry import wrap_pi
from .guidance_gains import DEFAULT_GAINS, GuidanceGains
from .law_basics import G_MPS2, start_throttle
from .observation import OBSERVATION_SIZE
from .plan_flight import PointGains, PointPilot

__all__ = ["DEFAULT_GAINS", "GuidanceGains", "GuidancePilot", "HandsOff", "load_guidance"]

GUIDANCE_FILE = "guidance.toml"
MODES = ("approach", "track", "hands-off")
ISA_LAPSE = 2.2558e-5  # 1/m: troposphere density ratio (1 - ISA_LAPSE h) ** ISA_EXPONENT
ISA_EXPONENT = 4.2559


class Command(NamedTuple):
    """What guidance asks of the control loops."""

    heading: float  # rad
    los_rate: float  # rad/s, the heading-rate feed-forward
    speed: float  # m/s
    bank_limit: float  # rad
    climb_offset: float  # m above the target's altitude (a speed surplus stored as height)


def _collision_course(to_aim: np.ndarray, aim_vel: np.ndarray, speed: float, fallback: float) -> float:
    """The heading at ``speed`` whose velocity relative to a point moving at ``aim_vel`` points at
    it (the constant-bearing course), or ``fallback`` where there is none."""
    unit = to_aim / max(float(np.hypot(*to_aim)), 1.0)
    along = float(aim_vel @ unit)
    disc = along * along - float(aim_vel @ aim_vel) + speed * speed
    if disc <= 0.0 or -along + math.sqrt(disc) <= 0.0:
        return fallback
    return course(aim_vel + (-along + math.sqrt(disc)) * unit)


def _low_pass(state: float | None, value: float, step_s: float, time_constant_s: float) -> float:
    """One step of a first-order low-pass filter (``state`` None: it starts at ``value``; a time constant
    <= 0: no filter)."""
    if time_constant_s <= 0.0 or state is None:
        return value
    return state + (value - state) * min(1.0, step_s / time_constant_s)


def _density_ratio(alt_m: float) -> float:
    """ISA density / sea level (troposphere; constant-temperature layer above 11 km not modelled)."""
    return (1.0 - ISA_LAPSE * min(alt_m, 11000.0)) ** ISA_EXPONENT


class GuidancePilot:
    """The pursuit law as a pilot: ``act(observation) -> (s_x, s_y, tau, rho)``."""

    def __init__(self, mode: str, gains: GuidanceGains | None = None, agent_step_s: float = 0.2,
                 name: str = "guidance", contract: Contract | None = None,
                 attitude_limits_deg: tuple[float, float] | None = None):
        if mode not in ("approach", "track"):
            raise ModuleError(f"guidance mode {mode!r}: expected 'approach' or 'track'")
        self.mode, self.gains, self.step_s, self.name = mode, gains or DEFAULT_GAINS[mode], agent_step_s, name
        self.contract = contract or _contract(mode)
        self.flight_mode = self.contract.flight_mode
        if self.flight_mode == "stabilised" and attitude_limits_deg is None:
            raise ModuleError(f"guidance module {name}: the stabilised mode needs the vehicle's roll and pitch "
                              "limits ([stabilised] roll_limit_deg, pitch_limit_deg in guidance.toml)")
        self._limits = tuple(math.radians(x) for x in attitude_limits_deg) if attitude_limits_deg else None
        self.last_inference_s = math.nan
        self.reset()

    def reset(self, trim_throttle: float | None = None, held_throttle: float | None = None) -> None:
        """Active from here: its throttle law starts at ``start_throttle``."""
        self.trim_throttle = start_throttle(trim_throttle, held_throttle)
        g = self.gains
        self._track = (ReportTrack(g.target_speed_window_s, g.target_rate_window_s, self.step_s)
                       if g.target_speed_window_s > 0.0 else
                       TargetTrack(g.target_window_s, self.step_s, round(g.target_climb_fit_degree)))
        self._dz = None  # the low-passed altitude difference (altitude_filter_s)
        self._pitch_cmd = None  # the low-passed pitch command (pitch_filter_s)
        self._i_path = self._i_pitch = self._i_bank = self._i_speed = 0.0
        self._beta_steady = 0.0  # the sideslip washout's low-pass state
        self._side = 0.0  # which side of the target a go-around passes (+1 clockwise / -1), 0 = not chosen
        self._weave = 0.0  # the weave's current side (+1 right of the line of sight, -1 left)

    def act(self, observation: np.ndarray) -> np.ndarray:
        if observation.shape != (OBSERVATION_SIZE,):
            raise ValueError(f"observation of shape {observation.shape}: expected ({OBSERVATION_SIZE},)")
        started = time.perf_counter()
        pic = Picture(observation, self._track)
        if self.gains.own_lead_s or self.gains.target_lead_s:
            pic.predict(self.gains.own_lead_s, self.gains.target_lead_s)
        action = self._fly(pic, self._guide(pic))
        self.last_inference_s = time.perf_counter() - started
        return action

    # ------------------------------------------------------------------ guidance
    def _guide(self, pic: Picture) -> Command:
        g = self.gains
        rel_h = pic.rel[:2]
        range_h = float(np.hypot(*rel_h))
        target_speed = float(np.hypot(*pic.target_vel))
        if target_speed < 1.0:  # no history yet (the first step): pursue, hold speed
            return Command(course(rel_h), 0.0, pic.speed, math.radians(g.bank_max_deg), 0.0)
        course_t = course(pic.target_vel)
        # Signed aspect: the UAV's angle around the target from its tail (+ = clockwise seen from above).
        aspect = wrap_pi(course(-rel_h) - course_t - math.pi)
        # The side a go-around passes on is chosen behind the target (or at the start) and kept until
        # behind it again: the aspect is counted on past 180 deg rather than flipping sides at the nose.
        if self._side == 0.0 or abs(aspect) < math.radians(g.direct_aspect_deg):
            self._side = 1.0 if aspect >= 0.0 else -1.0
        if aspect * self._side < 0.0:
            aspect += 2.0 * math.pi * self._side
        around = clip((abs(aspect) - math.radians(g.direct_aspect_deg))
                       / math.radians(g.around_aspect_deg - g.direct_aspect_deg), 0.0, 1.0)
        # The aim point: on the tail (the target itself in close), or on the go-around circle.
        tail = clip(range_h - g.pursuit_range_m, 0.0, g.standoff_m)
        radius = (1.0 - around) * tail + around * g.clear_range_m
        polar = course_t + math.pi + self._side * max(0.0, abs(aspect) - math.radians(g.sweep_deg)) * around
        offset = radius * np.array([math.cos(polar), math.sin(polar)])  # target -> aim point
        to_aim = rel_h + offset
        # It moves with the target and turns with it: v_aim = v_t + omega x offset.
        closing = pic.target_vel + pic.target_rate * np.array([-offset[1], offset[0]]) - pic.vel[:2]
        los_rate = (to_aim[0] * closing[1] - to_aim[1] * closing[0]) / max(float(to_aim @ to_aim), 1.0)
        heading = course(to_aim)
        if around > 0.0:  # going around: fly the relative velocity at the aim point (a straight path
            heading += around * wrap_pi(_collision_course(to_aim, pic.target_vel, pic.speed, heading) - heading)
            los_rate *= 1.0 - around  # in the target's frame), so that its motion cannot sweep us in front
        # Speed schedule on the 3-D range; no more closure than idle braking can stop by stop_range_m.
        receding = float(pic.target_vel @ rel_h) / max(range_h, 1.0)  # target speed away along the LOS
        brake = math.sqrt(2.0 * g.brake_decel_mps2 * max(0.0, pic.distance - g.stop_range_m))
        closure = min(clip(g.range_gain_per_s * (pic.distance - g.desired_range_m),
                            -g.opening_max_mps, g.closure_max_mps), brake)
        speed = clip((1.0 - around) * (receding + closure) + around * g.cruise_speed_mps,
                      g.speed_min_mps, g.speed_max_mps)
        alpha_excess = math.degrees(pic.alpha) - g.alpha_soft_deg  # in level flight alpha is known, wind or not
        if alpha_excess > 0.0:
            speed = max(speed, pic.speed + g.alpha_speed_gain_mps_deg * alpha_excess)
        # Bank limit: more than the base where matching the target's own turn needs it.
        match = math.atan(pic.speed * abs(pic.target_rate) / G_MPS2) * g.bank_turn_margin
        bank_limit = clip(match, math.radians(g.bank_max_deg), math.radians(g.bank_hard_max_deg))
        # A speed surplus: store it as height (up to trade_height_max_m: a climb slows at once,
        # idle only at ~0.3 m/s^2). Weave when the tail chase to come (V - target speed) closes
        # faster than the braking curve -- a target crossing the line of sight recedes slowly now,
        # but pursuit ends behind it -- by the heading offset whose closure (V cos offset -
        # receding now) is on the curve.
        climb_offset = 0.0
        surplus = pic.speed - target_speed - brake
        if around < 0.5 and pic.speed > speed:
            climb_offset = min(g.trade_height_max_m, (pic.speed ** 2 - speed ** 2) / (2.0 * G_MPS2))
        if around < 0.5 and surplus > g.weave_margin_mps:
            cos_offset = clip((receding + brake) / pic.speed, math.cos(math.radians(g.weave_max_deg)), 1.0)
            if abs(pic.target_rate) > math.radians(g.weave_turn_rate_deg_s):
                self._weave = -1.0 if pic.target_rate > 0.0 else 1.0  # outside its turn: lag, never cut inside
            elif self._weave == 0.0:
                self._weave = 1.0 if aspect >= 0.0 else -1.0  # first toward the tail
            elif self._weave * aspect < -math.radians(g.weave_aspect_deg):
                self._weave = -self._weave  # far enough across the tail: turn back
            offset = math.acos(cos_offset)
            if g.weave_closure_margin_mps > 0.0:  # the closure flown, not the one the offset's geometry meant:
                closure_now = float(pic.vel[:2] @ rel_h) / max(range_h, 1.0) - receding  # (a tailwind along the
                if closure_now > brake + g.weave_closure_margin_mps:  # LOS adds to V, not to V cos(offset))
                    offset = max(offset, math.radians(g.weave_closure_offset_deg))
            heading += self._weave * offset
            bank_limit = math.radians(g.bank_hard_max_deg)  # tight reversals, and the drag of a hard turn
        elif surplus < 0.0:
            self._weave = 0.0
        return Command(heading, g.los_rate_gain * los_rate, speed, bank_limit, climb_offset)

    # ------------------------------------------------------------------ control loops
    def _fly(self, pic: Picture, cmd: Command) -> np.ndarray:
        g, dt = self.gains, self.step_s
        scale = self._control_scale(pic)
        # Lateral: heading -> heading rate -> coordinated bank -> aileron.
        rate_max = math.radians(g.heading_rate_max_deg_s)
        rate_cmd = clip(g.heading_gain_per_s * wrap_pi(cmd.heading - pic.psi) + cmd.los_rate, -rate_max, rate_max)
        bank_cmd = clip(math.atan(pic.speed * rate_cmd / G_MPS2), -cmd.bank_limit, cmd.bank_limit)
        bank_err = bank_cmd - pic.phi
        self._i_bank = clip(self._i_bank + g.bank_i_per_s * bank_err * dt, -0.1, 0.1)
        s_x = (g.bank_p * bank_err - g.roll_rate_d * pic.p + self._i_bank) * scale
        # Vertical: altitude error -> flight-path angle -> pitch -> elevator (+ = nose down).
        path_max = math.radians(g.path_angle_max_deg)
        climb_cmd = pic.target_climb + g.altitude_gain_per_s * (self._altitude_difference(pic) + cmd.climb_offset)
        path_cmd = clip(math.asin(clip(climb_cmd / pic.speed, -1.0, 1.0)), -path_max, path_max)
        path_err = path_cmd - pic.gamma
        self._i_path = clip(self._i_path + g.path_i_per_s * path_err * dt, -path_max, path_max)
        cos_phi = math.cos(pic.phi)
        pitch_cmd = path_cmd + pic.alpha * cos_phi + g.path_p * path_err + self._i_path
        pitch_cmd = self._pitch_filtered(pitch_cmd)
        pitch_cmd = min(pitch_cmd, pic.gamma + math.radians(g.alpha_max_deg) * cos_phi)  # alpha limit
        pitch_err = pitch_cmd - pic.theta
        turn_q = G_MPS2 * math.sin(pic.phi) ** 2 / max(cos_phi, 0.3) / pic.speed  # a level turn's pitch rate
        self._i_pitch = clip(self._i_pitch + g.pitch_i_per_s * pitch_err * dt, -0.3, 0.3)
        s_y = -(g.pitch_p * pitch_err - g.pitch_rate_d * (pic.q - turn_q) + self._i_pitch) * scale
        if self._limits is not None:  # stabilised: the attitude itself, as a share of the vehicle's limits
            s_x, s_y = bank_cmd / self._limits[0], -pitch_cmd / self._limits[1]
        # Yaw damper: sideslip to zero (v > 0: nose left of the wind -> right pedal), damp yaw rate
        # about a coordinated turn's.
        turn_r = G_MPS2 * math.sin(pic.phi) / pic.speed
        self._beta_steady += (pic.beta - self._beta_steady) * min(1.0, dt / g.sideslip_washout_s)
        rho = (g.sideslip_p * (pic.beta - self._beta_steady) - g.yaw_rate_d * (pic.r - turn_r)) * scale
        if self._limits is not None:
            rho = 0.0  # the vehicle coordinates the turn
        # Speed -> throttle: PI about the trim throttle, climb feed-forward; integrate only unsaturated.
        speed_err = cmd.speed - pic.speed
        base = self.trim_throttle + g.throttle_climb_ff * path_cmd
        tau = base + g.speed_p * speed_err + self._i_speed
        if 0.0 < tau < 1.0 or (tau >= 1.0) != (speed_err > 0.0):
            self._i_speed = clip(self._i_speed + g.speed_i_per_s * speed_err * dt, -1.0, 1.0)
        # what track() needs to put the integrators where the flown action would have had them
        self._terms = (scale, s_x / scale - self._i_bank if self._limits is None else None,
                       -s_y / scale - self._i_pitch if self._limits is None else None, tau - self._i_speed)
        return np.array([clip(s_x, -1.0, 1.0), clip(s_y, -1.0, 1.0), clip(tau, 0.0, 1.0),
                         clip(rho, -1.0, 1.0)], dtype=np.float32)

    def track(self, flown: np.ndarray, tracking_s: float | None = None) -> None:
        """Another pilot flew ``flown`` instead of this decision's action: back-calculation.

        A PID loop that is not in control winds its integrators up against errors it cannot
        correct -- a teacher labelling a student's flight (training.dagger) would then answer with
        its integrators at their limits, not what it would do from there. As a controller's
        anti-windup does (back-calculation, Astrom and Hagglund), each inner-loop integrator is
        drawn toward the value that would have made this decision's output the flown action, with
        the tracking time constant ``tracking_s`` (None or one agent step: set to it at once)."""
        scale, roll_terms, pitch_terms, speed_terms = self._terms
        k = 1.0 if tracking_s is None else min(1.0, self.step_s / max(tracking_s, 1e-9))
        if roll_terms is not None:
            self._i_bank += k * (clip(float(flown[0]) / scale - roll_terms, -0.1, 0.1) - self._i_bank)
            self._i_pitch += k * (clip(-float(flown[1]) / scale - pitch_terms, -0.3, 0.3) - self._i_pitch)
        self._i_speed += k * (clip(float(flown[2]) - speed_terms, -1.0, 1.0) - self._i_speed)

    def _altitude_difference(self, pic: Picture) -> float:
        """d^z, low-passed with ``altitude_filter_s`` (noisy ADS-B altitudes)."""
        self._dz = _low_pass(self._dz, float(pic.rel[2]), self.step_s, self.gains.altitude_filter_s)
        return self._dz

    def _pitch_filtered(self, pitch_cmd: float) -> float:
        """The pitch command, low-passed with ``pitch_filter_s``: a gust moves alpha and the flight-path
        angle at once, and a command that follows them hands the turbulence to the pitch."""
        self._pitch_cmd = _low_pass(self._pitch_cmd, pitch_cmd, self.step_s, self.gains.pitch_filter_s)
        return self._pitch_cmd

    def _control_scale(self, pic: Picture) -> float:
        """Surface effectiveness goes with dynamic pressure: gains scale by q_ref / q."""
        g = self.gains
        q_ratio = _density_ratio(pic.alt) * pic.speed ** 2 / (_density_ratio(g.reference_alt_m)
                                                             * g.reference_speed_mps ** 2)
        return clip(1.0 / max(q_ratio, 1e-3), 0.5, 4.0)


class HandsOff:
    """The floor baseline: neutral stick and pedal at the trim throttle."""

    def __init__(self, name: str = "hands-off", contract: Contract | None = None):
        self.name = name
        self.contract = contract or _contract("hands-off")
        self.last_inference_s = math.nan
        self.reset()

    def reset(self, trim_throttle: float | None = None, held_throttle: float | None = None) -> None:
        self.throttle = start_throttle(trim_throttle, held_throttle)

    def act(self, observation: np.ndarray) -> np.ndarray:
        if observation.shape != (OBSERVATION_SIZE,):
            raise ValueError(f"observation of shape {observation.shape}: expected ({OBSERVATION_SIZE},)")
        self.last_inference_s = 0.0
        return np.array([0.0, 0.0, self.throttle, 0.0], dtype=np.float32)


def _contract(mode: str) -> Contract:
    missions = [] if mode == "hands-off" else [mode]
    return Contract(aircraft="any", missions=missions, reward="none", kind="guidance",
                    command=f"companion.guidance ({mode})", machine="", code_version="")


POINT_MODE = "point"  # flies to a plan item's point (companion.plan_flight.PointPilot)


def _point_pilot(folder: Path, path: Path, contract: Contract, data: dict, limits):

    if limits is None:
        raise ModuleError(f"{path}: mode 'point' flies in the stabilised flight mode: expected flight_mode "
                          "\"stabilised\" in module.json and a [stabilised] table")
    gains = data.get("gains", {})
    unknown = sorted(set(gains) - set(PointGains._fields))
    if unknown:
        raise ModuleError(f"{path}: unknown gain(s) {unknown} of mode 'point'; expected some of "
                          f"{list(PointGains._fields)}")
    pilot = PointPilot(module_name(folder), PointGains(**{k: float(v) for k, v in gains.items()}),
                       limits_deg=limits)
    pilot.contract = contract
    return pilot


def load_guidance(folder: str | Path, aircraft: str | None = None, mission: str | None = None,
                  agent_step_s: float | None = None, contract: Contract | None = None):
    """The pilot of a guidance module folder (``module.json`` + ``guidance.toml``)."""
    from .missions import MissionError, load_mission

    folder = Path(folder)
    contract = contract or read_contract(folder)
    check_contract(contract, aircraft=aircraft, where=str(folder))
    path = folder / GUIDANCE_FILE
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ModuleError(f"guidance module {folder}: cannot read {GUIDANCE_FILE}: {exc}") from exc
    unknown = sorted(set(data) - {"mode", "gains", "stabilised"})
    if unknown:
        raise ModuleError(f"{path}: unknown field(s) {unknown}; expected 'mode', a [gains] table and, for the "
                          "stabilised flight mode, a [stabilised] table")
    limits = None
    if contract.flight_mode == "stabilised":
        table = data.get("stabilised", {})
        try:
            limits = (float(table["roll_limit_deg"]), float(table["pitch_limit_deg"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModuleError(f"{path}: the stabilised flight mode needs [stabilised] roll_limit_deg and "
                              f"pitch_limit_deg (the vehicle's limits, aircraft/*/stabilised.toml): {exc}") from exc
    mode = data.get("mode")
    if mode == POINT_MODE:  # a plan's position items (companion.plan_flight): stabilised only
        return _point_pilot(folder, path, contract, data, limits)
    if mode not in MODES:
        raise ModuleError(f"{path}: mode = {mode!r}: expected one of {MODES + (POINT_MODE,)}")
    if mission is not None and mode != "hands-off" and mission not in contract.missions:  # a variant of its kind flies too
        try:
            kind = load_mission(mission).kind
        except MissionError as exc:
            raise ModuleError(f"guidance module {folder}: {exc}") from exc
        if kind != mode:
            raise ModuleError(f"module {folder} does not match: mode {mode!r}, requested mission "
                              f"{mission!r} of kind {kind!r}")
    if mode == "hands-off":
        return HandsOff(module_name(folder), contract)
    if agent_step_s is None:  # the mission's agent step: the frames' spacing in the stack
        flown = mission or (contract.missions[0] if contract.missions else None)
        agent_step_s = load_mission(flown).agent_step_s if flown else 0.2
    gains = DEFAULT_GAINS[mode].updated(data.get("gains", {}), str(path))
    return GuidancePilot(mode, gains, agent_step_s, module_name(folder), contract, limits)
