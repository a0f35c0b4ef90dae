"""Flight tests of an aircraft in real JSBSim: the figures of ``aircraft/README.md``.

Each test starts from a fresh trimmed flight at the paper's start condition (25,000 ft,
500 ft/s true airspeed) unless it says otherwise, and returns plain numbers (the tests in
``tests/aircraft`` assert on them; ``modpilot aircraft --report`` prints them).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .fdm import Controls, FlightDynamics, InitialConditions
from .state import FT_TO_M, M_TO_FT

START_ALT_FT = 25_000.0
START_TAS_FPS = 500.0


def cruise_start(alt_ft: float = START_ALT_FT, tas_fps: float = START_TAS_FPS) -> InitialConditions:
    return InitialConditions(lat_deg=4.5, lon_deg=3.5, alt_m=alt_ft * FT_TO_M, tas_mps=tas_fps * FT_TO_M)


def _trimmed(fdm: FlightDynamics, alt_ft: float = START_ALT_FT) -> Controls:
    fdm.reset(cruise_start(alt_ft))
    return Controls(throttle_norm=fdm.trim.throttle_norm)


def hold(fdm: FlightDynamics, seconds: float = 60.0) -> tuple[float, float]:
    """Neutral stick, trim throttle: the largest altitude (ft) and heading (deg) excursions."""
    neutral = _trimmed(fdm)
    start = fdm.state()
    worst_alt_ft = worst_hdg_deg = 0.0
    for _ in range(int(seconds * fdm.frame_rate_hz / 12)):
        s = fdm.step(neutral, 12)
        worst_alt_ft = max(worst_alt_ft, abs(s.alt_m - start.alt_m) * M_TO_FT)
        d_psi = (s.psi_rad - start.psi_rad + math.pi) % (2 * math.pi) - math.pi
        worst_hdg_deg = max(worst_hdg_deg, abs(math.degrees(d_psi)))
    return worst_alt_ft, worst_hdg_deg


def response(fdm: FlightDynamics, seconds: float = 2.0, **deflection: float) -> dict[str, float]:
    """Changes after ``seconds`` of one control input from trim, against trim held as is.

    ``deflection`` is one of ``aileron_norm``, ``elevator_norm``, ``rudder_norm`` (added to
    neutral) or ``throttle_norm`` (absolute). Returns d(phi, theta, psi) in deg and du in ft/s.
    """
    frames = int(seconds * fdm.frame_rate_hz)
    neutral = _trimmed(fdm)
    base = fdm.step(neutral, frames)
    moved = _trimmed(fdm)
    pushed = Controls(**{**asdict(moved), **deflection})
    s = fdm.step(pushed, frames)
    return {
        "dphi_deg": math.degrees(s.phi_rad - base.phi_rad),
        "dtheta_deg": math.degrees(s.theta_rad - base.theta_rad),
        "dpsi_deg": math.degrees((s.psi_rad - base.psi_rad + math.pi) % (2 * math.pi) - math.pi),
        "du_fps": (s.u_mps - base.u_mps) * M_TO_FT,
        "p_dps": math.degrees(s.p_rps), "q_dps": math.degrees(s.q_rps), "r_dps": math.degrees(s.r_rps),
    }


def roll_rate_full_stick(fdm: FlightDynamics, seconds: float = 3.0) -> float:
    """Peak roll rate (deg/s) with full right stick from trim."""
    neutral = _trimmed(fdm)
    full_right = Controls(aileron_norm=1.0, throttle_norm=neutral.throttle_norm)
    peak = 0.0
    for _ in range(int(seconds * fdm.frame_rate_hz / 6)):
        peak = max(peak, fdm.step(full_right, 6).p_rps)
    return math.degrees(peak)


def climb_rate_full_throttle(fdm: FlightDynamics, seconds: float = 90.0) -> float:
    """Sustained climb rate (ft/min) at full throttle while a speed-on-pitch loop holds 500 ft/s.

    The loop: a pitch attitude command from the airspeed error, an elevator command from
    the pitch error and pitch rate. The mean climb rate of the last half is reported.
    """
    _trimmed(fdm)
    target_tas_mps = START_TAS_FPS * FT_TO_M
    theta_cmd = fdm.state().theta_rad
    climbs = []
    steps = int(seconds * fdm.frame_rate_hz / 12)
    s = fdm.state()
    for i in range(steps):
        # Too fast -> pitch up. Elevator +1 is stick forward (nose down).
        theta_cmd += 0.0004 * (s.tas_mps - target_tas_mps)
        theta_cmd = max(-0.2, min(0.5, theta_cmd))
        elevator = -2.0 * (theta_cmd - s.theta_rad) + 1.0 * s.q_rps
        s = fdm.step(Controls(elevator_norm=elevator, throttle_norm=1.0), 12)
        if i >= steps // 2:
            climbs.append(-s.vd_mps)
    return sum(climbs) / len(climbs) * M_TO_FT * 60.0


def stall_and_impact(fdm: FlightDynamics, alt_ft: float = 6_000.0, max_s: float = 400.0) -> dict[str, float]:
    """Full back stick, idle, from a slow start until the ground: peak alpha, impact, finiteness.

    Every state on the way is read through :meth:`FlightDynamics.state`, which raises
    ``NonFiniteStateError`` on NaN/inf, so returning at all means the model stayed finite.
    """
    fdm.reset(InitialConditions(lat_deg=4.5, lon_deg=3.5, alt_m=alt_ft * FT_TO_M,
                                tas_mps=250.0 * FT_TO_M))
    back = Controls(elevator_norm=-1.0, aileron_norm=0.3, rudder_norm=1.0, throttle_norm=0.0)
    peak_alpha = 0.0
    min_alt_m = math.inf
    frames = 0
    impact_s = math.nan
    while frames < max_s * fdm.frame_rate_hz:
        s = fdm.step(back, 12)
        frames += 12
        peak_alpha = max(peak_alpha, s.alpha_rad)
        min_alt_m = min(min_alt_m, s.alt_m)
        if s.alt_m < 5.0 and math.isnan(impact_s):
            impact_s = s.time_s
        if not math.isnan(impact_s) and s.time_s > impact_s + 5.0:  # 5 s on the ground
            break
    return {"peak_alpha_deg": math.degrees(peak_alpha), "impact_s": impact_s,
            "min_alt_m": min_alt_m, "end_s": fdm.state().time_s}


@dataclass(frozen=True)
class AircraftFigures:
    """The table of ``aircraft/README.md`` for one aircraft."""

    aircraft: str
    weight_lbs: float
    span_ft: float
    wing_area_ft2: float
    engines: int
    static_thrust_lbf: float
    thrust_to_weight: float
    ixx_slug_ft2: float
    trim_throttle: float
    trim_alpha_deg: float
    roll_rate_dps: float
    climb_rate_fpm: float
    hold_alt_ft: float
    hold_hdg_deg: float


def measure(aircraft: str) -> AircraftFigures:
    """Fly every flight test on ``aircraft`` and collect its figures."""
    fdm = FlightDynamics(aircraft)
    fdm.reset(cruise_start())
    trim = fdm.trim
    weight_lbs = fdm["inertia/weight-lbs"]  # tanks full, at the start of a flight
    static_thrust = _static_thrust_lbf(fdm)
    hold_alt, hold_hdg = hold(fdm)
    return AircraftFigures(
        aircraft=aircraft,
        weight_lbs=weight_lbs,
        span_ft=fdm["metrics/bw-ft"],
        wing_area_ft2=fdm["metrics/Sw-sqft"],
        engines=fdm.num_engines,
        static_thrust_lbf=static_thrust,
        thrust_to_weight=static_thrust / weight_lbs,
        ixx_slug_ft2=fdm["inertia/ixx-slugs_ft2"],
        trim_throttle=trim.throttle_norm,
        trim_alpha_deg=math.degrees(trim.alpha_rad),
        roll_rate_dps=roll_rate_full_stick(fdm),
        climb_rate_fpm=climb_rate_full_throttle(fdm),
        hold_alt_ft=hold_alt,
        hold_hdg_deg=hold_hdg,
    )


def _static_thrust_lbf(fdm: FlightDynamics) -> float:
    """Full-throttle thrust at sea level, nearly standing still, after the engines spool up."""
    fdm.reset(InitialConditions(lat_deg=4.5, lon_deg=3.5, alt_m=2.0, tas_mps=0.5), trim=False)
    fdm.step(Controls(throttle_norm=1.0), 10 * fdm.frame_rate_hz)  # engines spool up in ~10 s
    return sum(fdm[f"propulsion/engine[{i}]/thrust-lbs"] for i in range(fdm.num_engines))
