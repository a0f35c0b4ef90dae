"""The stabilised mode's inner loops: their config, their signs, and flight tests in real JSBSim.

The flight tests are the tuning targets: both UAVs at 15,000-35,000 ft and 150 m/s track a
30 deg roll step and a +-5 deg pitch step within a couple of seconds without oscillation, and
hold wings level and the nose on the horizon with neutral controls in moderate turbulence.
"""
import math
import shutil

import numpy as np
import pytest

from modpilot.aircraft import AIRCRAFT_DIR
from modpilot.mavlink_defs.flight_modes import MANUAL, STABILISED, UnknownFlightMode
from modpilot.sitl import Controls, World, parse_scenario
from modpilot.sitl.stabilised import (CONFIG_FILE, Stabiliser, StabilisedModeUnavailable, StabiliserConfigError,
                                      has_stabilised_mode, load_gains)
from modpilot.sitl.state import LoopSample

TYPES = ["uav_type1", "uav_type2"]
LEVEL = LoopSample(phi_rad=0.0, theta_rad=0.0, p_rps=0.0, q_rps=0.0, r_rps=0.0, beta_rad=0.0, tas_mps=150.0,
                   qbar_pa=6380.0)


def _scenario(alt_ft: float, turbulence: int = 0):
    data = {"name": f"level-{alt_ft:g}", "description": "straight and level at 150 m/s",
            "own_ship": {"lat_deg": 4.5, "lon_deg": 3.5, "alt_ft": alt_ft, "u_fps": 492.0, "heading_deg": 0.0},
            "target": {"range_km": 8.0, "bearing_deg": 0.0, "alt_offset_ft": 0.0, "heading_deg": 0.0,
                       "speed_fps": 300.0}}
    if turbulence:
        data["atmosphere"] = {"turbulence": {"severity": turbulence}}
    return parse_scenario(data, "test")


# ---------------------------------------------------------------- config
@pytest.mark.parametrize("name", TYPES)
def test_each_uav_ships_its_limits_and_gains(name):
    gains = load_gains(name)
    assert has_stabilised_mode(name) and (AIRCRAFT_DIR / name / CONFIG_FILE).is_file()
    assert gains.roll_limit_deg == 45.0 and gains.pitch_limit_deg == 15.0


def _copy_aircraft(tmp_path, text: str):
    folder = tmp_path / "uav_type1"
    shutil.copytree(AIRCRAFT_DIR / "uav_type1", folder)
    (folder / CONFIG_FILE).write_text(text)
    return str(folder / "uav_type1.xml")


def test_a_misspelt_or_missing_gain_is_named(tmp_path):
    text = (AIRCRAFT_DIR / "uav_type1" / CONFIG_FILE).read_text()
    with pytest.raises(StabiliserConfigError, match="unknown field 'roll_limt_deg'. Did you mean 'roll_limit_deg'"):
        load_gains(_copy_aircraft(tmp_path / "a", text.replace("roll_limit_deg", "roll_limt_deg")))
    with pytest.raises(StabiliserConfigError, match="missing pitch_p"):
        load_gains(_copy_aircraft(tmp_path / "b", text.replace("pitch_p = ", "# pitch_p = ")))
    with pytest.raises(StabiliserConfigError, match="roll_limit_deg = 90.0"):
        load_gains(_copy_aircraft(tmp_path / "c", text.replace("roll_limit_deg = 45.0", "roll_limit_deg = 90.0")))


def test_an_aircraft_without_a_config_has_no_stabilised_mode():
    world = World("f16", _scenario(25_000))
    assert not has_stabilised_mode("f16") and world.flight_mode == MANUAL
    with pytest.raises(StabilisedModeUnavailable, match="aircraft 'f16' has no stabilised mode"):
        world.set_flight_mode(STABILISED)
    assert world.flight_mode == MANUAL


def test_an_unknown_mode_name_gets_a_did_you_mean():
    with pytest.raises(UnknownFlightMode, match="'stabilized' is not a flight mode. Did you mean 'stabilised'"):
        World("uav_type1", _scenario(25_000), flight_mode="stabilized")


# ---------------------------------------------------------------- signs (pure)
def _loops(name="uav_type1") -> Stabiliser:
    return Stabiliser(load_gains(name), 1 / 120)


def test_targets_are_the_stick_times_the_limits():
    loops = _loops()
    roll, pitch = loops.targets_rad(Controls(aileron_norm=2 / 3, elevator_norm=-1 / 3))
    assert math.degrees(roll) == pytest.approx(30.0) and math.degrees(pitch) == pytest.approx(5.0)
    roll, pitch = loops.targets_rad(Controls(aileron_norm=-3.0, elevator_norm=3.0))  # clipped to the limits
    assert math.degrees(roll) == pytest.approx(-45.0) and math.degrees(pitch) == pytest.approx(-15.0)


def test_each_loop_moves_its_surface_the_right_way():
    loops = _loops()
    right = loops.surfaces(Controls(aileron_norm=0.5, throttle_norm=0.7), LEVEL)
    assert right.aileron_norm > 0 and right.throttle_norm == 0.7  # bank right: stick right; throttle through
    up = _loops().surfaces(Controls(elevator_norm=-0.5), LEVEL)
    assert up.elevator_norm < 0  # nose-up target: stick back
    slip = _loops().surfaces(Controls(), LEVEL._replace(beta_rad=0.05))
    assert slip.rudder_norm > 0  # wind from the right: right pedal
    pedal = _loops().surfaces(Controls(rudder_norm=0.3), LEVEL)
    assert pedal.rudder_norm == pytest.approx(0.3)  # the pilot's pedal on top of a coordinated, level flight
    held = _loops().surfaces(Controls(), LEVEL._replace(phi_rad=0.1, p_rps=0.2))
    assert held.aileron_norm < 0  # neutral stick: wings back to level


def test_gains_scale_down_with_dynamic_pressure_and_integrators_reset():
    slow, fast = _loops(), _loops()
    low = slow.surfaces(Controls(elevator_norm=-0.1), LEVEL._replace(qbar_pa=3190.0))
    high = fast.surfaces(Controls(elevator_norm=-0.1), LEVEL._replace(qbar_pa=12760.0))
    assert low.elevator_norm == pytest.approx(4 * high.elevator_norm, rel=1e-2)  # scale 2 vs 0.5
    loops = _loops()
    first = loops.surfaces(Controls(elevator_norm=-0.1), LEVEL)
    later = [loops.surfaces(Controls(elevator_norm=-0.1), LEVEL) for _ in range(120)][-1]
    assert later.elevator_norm < first.elevator_norm  # the integrator adds up
    loops.reset()
    assert loops.surfaces(Controls(elevator_norm=-0.1), LEVEL) == first


# ---------------------------------------------------------------- flight tests (real JSBSim)
def _fly(world: World, controls, seconds: float, seed: int = 0):
    start = world.reset(seed=seed).own
    c = controls(start, world) if callable(controls) else controls
    return start, [world.step(c).own for _ in range(round(seconds / world.control_period_s))]


@pytest.fixture(scope="module", params=[(t, a) for t in TYPES for a in (15_000, 25_000, 35_000)],
                ids=lambda p: f"{p[0]}-{p[1] // 1000}kft")
def level_world(request):
    name, alt_ft = request.param
    return World(name, _scenario(alt_ft), control_period_s=0.1, flight_mode=STABILISED)


def _deg(x):
    return math.degrees(x)


def test_a_30_deg_roll_step_settles_within_three_seconds(level_world):
    limits = level_world.loops.gains
    # the pitch target held at the trimmed pitch: a pure roll step
    start, flight = _fly(level_world, lambda s, w: Controls(30 / limits.roll_limit_deg,
                                                            -_deg(s.theta_rad) / limits.pitch_limit_deg, 0.0,
                                                            w.trim.throttle_norm), 8.0)
    roll = [_deg(s.phi_rad) for s in flight]  # every 0.1 s
    assert max(roll) < 31.5  # < 5 % overshoot
    assert all(abs(r - 30.0) < 3.0 for r in roll[25:])  # within 10 % of the step from 2.5 s on
    assert all(abs(r - 30.0) < 0.5 for r in roll[50:])  # and within 0.5 deg from 5 s on: no oscillation
    assert max(abs(_deg(s.theta_rad - start.theta_rad)) for s in flight) < 1.5  # the pitch held in the turn
    assert max(abs(_deg(s.beta_rad)) for s in flight) < 2.0  # coordinated


@pytest.mark.parametrize("step_deg", [5.0, -5.0])
def test_a_5_deg_pitch_step_settles_within_two_seconds(level_world, step_deg):
    limits = level_world.loops.gains
    start, flight = _fly(level_world, lambda s, w: Controls(0.0, -(_deg(s.theta_rad) + step_deg)
                                                            / limits.pitch_limit_deg, 0.0, w.trim.throttle_norm),
                         6.0)
    error = [(_deg(s.theta_rad - start.theta_rad) - step_deg) * math.copysign(1, step_deg) for s in flight]
    assert max(error) < 0.25  # < 5 % overshoot
    assert all(abs(e) < 0.5 for e in error[20:])  # within 10 % of the step from 2 s on
    assert all(abs(e) < 0.2 for e in error[40:])
    assert max(abs(_deg(s.phi_rad)) for s in flight) < 0.5


@pytest.mark.parametrize("name", TYPES)
@pytest.mark.parametrize("alt_ft", [15_000, 35_000])
def test_neutral_controls_hold_wings_level_and_the_horizon_in_turbulence(name, alt_ft):
    world = World(name, _scenario(alt_ft, turbulence=4), flight_mode=STABILISED)  # moderate
    _, flight = _fly(world, lambda s, w: Controls(throttle_norm=w.trim.throttle_norm), 60.0, seed=3)
    after = flight[10:]  # from 2 s: the nose has come from the trimmed pitch to the horizon
    assert max(abs(_deg(s.beta_rad)) for s in after) > 0.3  # the air is rough: the loops have work to do
    assert max(abs(_deg(s.phi_rad)) for s in after) < 3.0
    assert max(abs(_deg(s.theta_rad)) for s in after) < 1.5
    assert math.sqrt(sum(_deg(s.phi_rad) ** 2 for s in after) / len(after)) < 1.5



def test_type_1_s_yaw_damper_holds_the_nose_in_severe_turbulence():
    # tracking needs |h^t - psi| < 5 deg for 30 s: the gusts' yaw is the nose's scatter, 1.47 deg sd at
    # 25,000 ft with yaw_rate_d 8 (1.87 with the 3 it had: docs/guidance.md, "Its yaw in gusts")
    world = World("uav_type1", _scenario(25_000, turbulence=6), flight_mode=STABILISED)
    _, flight = _fly(world, lambda s, w: Controls(throttle_norm=w.trim.throttle_norm), 60.0, seed=3)
    psi = np.unwrap([s.psi_rad for s in flight[10:]])
    k = np.arange(len(psi))
    assert _deg(np.std(psi - np.polyval(np.polyfit(k, psi, 1), k))) < 1.65

# ---------------------------------------------------------------- the world's mode
def _trajectory(world: World, seed: int, steps: int = 40):
    world.reset(seed=seed, noise_scale=5.0)
    return [world.step(Controls(0.4 * math.sin(k / 7), -0.1, 0.1, 0.7)).own for k in range(steps)]


def test_stabilised_flights_repeat_bit_for_bit_and_start_afresh_at_reset():
    a = _trajectory(World("uav_type1", "track", flight_mode=STABILISED), seed=4)
    used = World("uav_type1", "track", flight_mode=STABILISED)
    _trajectory(used, seed=9)  # a flight before: its integrators must not carry over
    b = _trajectory(used, seed=4)
    assert a == _trajectory(World("uav_type1", "track", flight_mode=STABILISED), seed=4)
    assert max(abs(x.alt_m - y.alt_m) for x, y in zip(a, b)) < 1e-6  # as manual flights (docs/architecture.md)
    assert max(abs(x.phi_rad - y.phi_rad) for x, y in zip(a, b)) < 1e-9


def test_a_mode_change_mid_flight_restarts_the_loops_and_manual_is_unchanged():
    manual = World("uav_type1", "track")
    plain = _trajectory(manual, seed=2)
    switched = World("uav_type1", "track", flight_mode=STABILISED)
    switched.set_flight_mode(MANUAL)
    assert _trajectory(switched, seed=2) == plain  # manual, bit for bit, after the loops existed
    # stabilised for 10 steps, manual for 5, stabilised again: the loops start from zero
    world = World("uav_type1", "track", flight_mode=STABILISED)
    world.reset(seed=2)
    for k in range(15):
        world.set_flight_mode(STABILISED if k < 10 else MANUAL)
        world.step(Controls(0.2, -0.1, 0.0, 0.7))
    world.set_flight_mode(STABILISED)
    assert world.loops.integrators() == (0.0, 0.0)
    pilot = Controls(0.2, -0.1, 0.0, 0.7)
    fresh = Stabiliser(world.loops.gains, 1 / 120).deflections(pilot, world.fdm.loop_sample())
    world.loops.hold(pilot)
    world.fdm.run(1)  # the first frame after the change: the JSBSim loops as a fresh reference flies it
    flown = tuple(world.fdm[f"fcs/{s}-cmd-norm"] for s in ("aileron", "elevator", "rudder"))
    assert flown == pytest.approx(fresh, abs=1e-12) and world.loops.integrators() != (0.0, 0.0)
