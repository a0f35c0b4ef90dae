"""The shipped scenario families (approach-any, track-any, approach+track-any): each draw
within the bounds docs/scenarios.md states, every pattern drawn, trim on both aircraft."""
import math

import numpy as np
import pytest

from modpilot.companion.geometry import ned_offset_m
from modpilot.sitl import Controls, Target, World, load_scenario, parse_scenario, scenario_data
from modpilot.sitl.state import FT_TO_M
from modpilot.sitl.vehicle import Vehicle, VehicleConfig
from tests.mavtools import fresh_instance

FAMILIES = ("approach-any", "track-any", "approach+track-any")
APPROACH_PATTERNS = {"straight", "turn-left", "turn-right", "weave"}
TRACK_PATTERNS = {"straight", "left", "right", "s-turn", "climb", "descent", "mixed"}


def draws(name, n=50):
    scenario = load_scenario(name)
    return [scenario.draw(np.random.default_rng(seed)) for seed in range(n)]


def geometry(d):
    """Range (m), the LOS bearing at the own-ship and the own-ship's bearing seen from the
    target, both in the horizontal plane (deg), and the altitude difference (ft)."""
    own, t = d.own_ship, d.target
    n, e, _ = ned_offset_m(own.lat_deg, own.lon_deg, own.alt_m, t.lat_deg, t.lon_deg, t.alt_m)
    back_n, back_e, _ = ned_offset_m(t.lat_deg, t.lon_deg, t.alt_m, own.lat_deg, own.lon_deg, own.alt_m)
    return (math.hypot(n, e), math.degrees(math.atan2(e, n)), math.degrees(math.atan2(back_e, back_n)),
            (t.alt_m - own.alt_m) / FT_TO_M)


def wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


def within_band(d, lo_ft=15000.0, hi_ft=35000.0):
    return all(lo_ft - 1e-6 <= alt / FT_TO_M <= hi_ft + 1e-6 for alt in (d.own_ship.alt_m, d.target.alt_m))


def check_track_segments(segments):
    for i, s in enumerate(segments):
        if i < len(segments) - 1:
            assert 20.0 <= s.duration_s <= 120.0
        assert abs(s.turn_rate_deg_s) <= 3.0 and abs(s.climb_rate_fps) <= 20.0
        assert s.speed_fps is None or 250.0 <= s.speed_fps <= 450.0
    assert segments[-1].turn_rate_deg_s == 0.0 and segments[-1].climb_rate_fps == 0.0  # ends level


@pytest.mark.parametrize("name", ["approach-any", "approach+track-any"])
def test_approach_draws_stay_within_the_documented_bounds(name):
    found = set()
    for d in draws(name):
        own, t = d.own_ship, d.target
        distance_m, _, _, dz_ft = geometry(d)
        assert 30_000 * 0.999 <= distance_m <= 100_000 * 1.001
        assert 400.0 <= own.tas_mps / FT_TO_M <= 550.0 and 250.0 <= t.speed_mps / FT_TO_M <= 450.0
        assert within_band(d) and abs(dz_ft) <= 5000.0 + 1e-6
        assert all(abs(s.turn_rate_deg_s) <= 1.0 and s.climb_rate_fps == 0.0 for s in t.segments)
        found.add(d.values["target.segments"])
        if name == "approach+track-any":
            check_track_segments(t.after_handover)
    assert found == APPROACH_PATTERNS


def test_track_draws_stay_within_the_documented_bounds():
    found = set()
    for d in draws("track-any"):
        own, t = d.own_ship, d.target
        distance_m, los_deg, own_seen_deg, dz_ft = geometry(d)
        assert 4_000 * 0.999 <= distance_m <= 12_000 * 1.001
        assert abs(wrap_deg(los_deg - math.degrees(own.psi_rad))) <= 30.0 + 0.01  # own nose near the LOS
        assert abs(wrap_deg(own_seen_deg - math.degrees(t.heading_rad) - 180.0)) <= 60.0 + 0.01  # near its tail
        assert within_band(d) and abs(dz_ft) <= 2000.0 + 1e-6
        assert 450.0 <= own.tas_mps / FT_TO_M <= 550.0 and 250.0 <= t.speed_mps / FT_TO_M <= 450.0
        assert t.after_handover is None
        check_track_segments(t.segments)
        found.add(d.values["target.segments"])
    assert found == TRACK_PATTERNS


def test_the_combined_family_flies_track_anys_patterns_after_the_handover():
    combined = scenario_data("approach+track-any")["target"]
    assert combined["after_handover_segments"] == scenario_data("track-any")["target"]["segments"]
    assert combined["segments"] == scenario_data("approach-any")["target"]["segments"]


@pytest.mark.parametrize("base", ["approach-any", "track-any"])
def test_a_rough_family_is_its_base_in_rough_air(base):
    rough, plain = scenario_data(f"{base}-rough"), scenario_data(base)
    assert rough["own_ship"] == plain["own_ship"]  # the same starts ...
    assert {k: v for k, v in rough["target"].items() if k != "segments"} == \
        {k: v for k, v in plain["target"].items() if k != "segments"}
    assert rough["target"]["segments"]["choice"][:len(plain["target"]["segments"]["choice"])] == \
        plain["target"]["segments"]["choice"]  # ... the base's patterns, then (tracking) evasive, speed changes, sustained turns
    air = [d.atmosphere for d in draws(f"{base}-rough", 60)]
    severities = {a.turbulence.severity for a in air}
    assert severities == set(range(7))  # from off to severe, each drawn
    speeds_kt = [math.hypot(a.wind_north_mps, a.wind_east_mps) / 0.514444 for a in air]
    assert 0.0 <= min(speeds_kt) < 15.0 and 65.0 < max(speeds_kt) <= 80.0 + 1e-9  # calm to the robust suite's 80 kt


def test_the_rough_tracking_family_draws_its_evasive_and_speed_patterns():
    found = {d.values["target.segments"] for d in draws("track-any-rough", 120)}
    assert found == TRACK_PATTERNS | {"evasive", "speed changes", "left, sustained", "right, sustained"}


@pytest.mark.parametrize("name", FAMILIES + ("approach-any-rough", "track-any-rough"))
def test_the_target_keeps_to_its_band_for_a_whole_flight(name):
    for d in draws(name, 10):
        t = d.target
        target = Target(t.segments, t.envelope)
        target.reset(t.lat_deg, t.lon_deg, t.alt_m, t.heading_rad, t.speed_mps)
        for i in range(3000):  # 600 s
            if i == 500 and t.after_handover:
                target.restart(t.after_handover)
            s = target.step(0.2)
            assert 15000.0 - 1e-6 <= s.alt_m / FT_TO_M <= 35000.0 + 1e-6
            assert 250.0 - 1e-6 <= s.tas_mps / FT_TO_M <= 450.0 + 1e-6


@pytest.mark.parametrize("aircraft", ["uav_type1", "uav_type2"])
@pytest.mark.parametrize("alt_ft, u_fps", [(15000.0, 400.0), (15000.0, 550.0), (35000.0, 400.0), (35000.0, 550.0)])
def test_both_aircraft_trim_at_the_corners_of_the_families_envelope(aircraft, alt_ft, u_fps):
    data = scenario_data("approach-any")
    data["own_ship"].update(alt_ft=alt_ft, u_fps=u_fps)
    world = World(aircraft, parse_scenario(data, "approach-any at a corner"))
    world.reset(seed=0)
    assert 0.0 < world.trim.throttle_norm < 1.0
    assert world.state.own.tas_mps / FT_TO_M == pytest.approx(u_fps, rel=1e-6)


@pytest.mark.parametrize("aircraft", ["uav_type1", "uav_type2"])
@pytest.mark.parametrize("name", FAMILIES)
def test_both_aircraft_trim_on_draws_of_every_family(aircraft, name):
    world = World(aircraft, name)
    world.reset(seed=1)
    first = dict(world.drawn)
    for seed in range(6):
        s = world.reset(seed=seed, noise_scale=1.0)
        if seed == 1:
            assert world.drawn == first  # the same seed, the same draw
        assert 0.0 < world.trim.throttle_norm < 1.0
        assert world.drawn["target.segments"] in APPROACH_PATTERNS | TRACK_PATTERNS
        for _ in range(25):
            s = world.step(Controls(throttle_norm=world.trim.throttle_norm))
        assert abs(s.own.alt_m - world.start.alt_m) < 20.0  # trimmed: 5 s hands-off, level


def test_a_handover_starts_the_drawn_after_handover_patterns():
    world = World("uav_type1", "approach+track-any")
    world.reset(seed=11)
    after = world.draw.target.after_handover
    neutral = Controls(throttle_norm=world.trim.throttle_norm)
    for _ in range(10):
        world.step(neutral)
    world.handover()
    assert world.target.segments == after
    first = after[0]
    assert world.target.segment_at(0.0) == first


def test_the_sitl_vehicle_flies_a_family():
    """`modpilot sitl --scenario track-any`: the vehicle builds its world from the name."""
    vehicle = Vehicle(VehicleConfig(scenario="track-any", seed=3, lockstep=True, instance=fresh_instance()))
    try:
        assert vehicle.world.drawn["target.segments"] in TRACK_PATTERNS
        assert vehicle.state.own.alt_m == pytest.approx(vehicle.world.drawn["own_ship.alt_ft"] * FT_TO_M, abs=1.0)
    finally:
        vehicle.close()
