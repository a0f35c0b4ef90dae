"""Wind, turbulence and gusts through JSBSim's models (sitl.atmosphere, sitl.fdm)."""
import copy
import math

import pytest

from modpilot.sitl import Controls, Gusts, World, parse_scenario, scenario_data
from modpilot.sitl.atmosphere import KT_TO_MPS, air_velocity_mps
from modpilot.sitl.state import FT_TO_M


def world(atmosphere=None, aircraft="uav_type1"):
    data = copy.deepcopy(scenario_data("track"))
    if atmosphere is not None:
        data["atmosphere"] = atmosphere
    return World(aircraft, parse_scenario(data, "track + atmosphere"))


def fly(w, seed, seconds=40.0):
    first = w.reset(seed=seed)
    hands_off = Controls(throttle_norm=w.trim.throttle_norm)
    states = [first] + [w.step(hands_off) for _ in range(round(seconds / w.control_period_s))]
    return states


def excursion_ft(states):
    return max(abs(s.own.alt_m - states[0].own.alt_m) for s in states) / FT_TO_M


def test_air_from_the_east_moves_west():
    north, east = air_velocity_mps(10.0, math.radians(90.0))
    assert north == pytest.approx(0.0, abs=1e-12) and east == pytest.approx(-10.0)


def test_a_steady_wind_moves_the_ground_track_not_the_trim():
    still = fly(world(), 1)
    windy_world = world({"wind_speed_kt": 40.0, "wind_from_deg": 90.0})  # from the east
    windy = fly(windy_world, 1)
    wind_mps = 40.0 * KT_TO_MPS
    end = windy[-1].own
    assert end.ve_mps == pytest.approx(-wind_mps, abs=0.3)  # drifting west with the air
    assert end.tas_mps == pytest.approx(still[-1].own.tas_mps, abs=0.3)  # the same flight in the air
    assert abs(windy[0].own.beta_rad) < 1e-4  # no jolt: it starts trimmed in the moving air
    assert excursion_ft(windy) < 10.0  # and stays trimmed, as in still air
    n, e = end.lat_deg - still[-1].own.lat_deg, end.lon_deg - still[-1].own.lon_deg
    assert e < 0 and abs(n) < abs(e)  # 40 s of drift to the west


def test_the_trim_is_the_still_air_trim():
    a, b = world(), world({"wind_speed_kt": 30.0, "wind_from_deg": 200.0})
    a.reset(seed=0)
    b.reset(seed=0)
    assert a.trim == b.trim


def test_turbulence_disturbs_the_flight_and_repeats_for_a_seed():
    w = world({"turbulence": {"type": 3, "severity": 4}})
    first, other, again = fly(w, 5), fly(w, 6), fly(w, 5)
    assert first == again  # the same seed: the same draws, the same turbulence, bit for bit
    assert first != other
    assert "atmosphere.turbulence.seed" in w.drawn
    calm = fly(world(), 5)
    assert excursion_ft(first) > 10 * excursion_ft(calm)


def test_a_still_flight_after_a_disturbed_one_is_the_fresh_worlds_flight():
    fresh = fly(world(), 3)
    w = world({"wind_speed_kt": [20.0, 40.0], "turbulence": {"severity": 5},
               "gusts": {"first_s": 5.0, "vertical_fps": 20.0}})
    fly(w, 9, seconds=7.0)  # stopped mid-gust, in turbulence
    w.scenario = world().scenario
    again = fly(w, 3)
    worst_m = max(abs(a.own.alt_m - b.own.alt_m) for a, b in zip(fresh, again))
    assert worst_m < 1e-6 and again[0].own == fresh[0].own


def test_the_gust_profile_rises_holds_and_fades():
    g = Gusts(first_s=10.0, interval_s=20.0, rise_s=2.0, hold_s=1.0, fade_s=2.0,
              north_mps=0.0, east_mps=0.0, down_mps=-5.0)
    assert [g.factor(t) for t in (0.0, 9.9, 10.0, 11.0, 12.0, 12.5, 13.0, 14.0, 15.0, 20.0)] == pytest.approx(
        [0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.5, 0.0, 0.0])
    assert g.factor(31.0) == pytest.approx(0.5)  # the next gust, 20 s later


def test_an_upward_gust_lifts_the_aircraft():
    gusty = fly(world({"gusts": {"first_s": 5.0, "rise_s": 2.0, "hold_s": 2.0, "fade_s": 2.0,
                                  "vertical_fps": 30.0}}), 1, seconds=20.0)
    calm = fly(world(), 1, seconds=20.0)
    lift_ft = max(a.own.alt_m - b.own.alt_m for a, b in zip(gusty, calm)) / FT_TO_M
    assert lift_ft > 20.0
    # nothing before the first gust (4 s): the same flight (alpha, beta now from JSBSim's aero)
    assert gusty[20].own[:17] == calm[20].own[:17]


@pytest.mark.parametrize("aircraft", ["uav_type1", "uav_type2"])
def test_both_aircraft_trim_and_fly_in_the_wind(aircraft):
    w = world({"wind_speed_kt": [10.0, 60.0], "wind_from_deg": [0.0, 360.0], "turbulence": {"severity": 3}},
              aircraft)
    for seed in range(2):
        states = fly(w, seed, seconds=10.0)
        assert all(math.isfinite(s.own.alt_m) for s in states)
