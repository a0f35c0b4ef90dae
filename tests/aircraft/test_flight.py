"""Flight tests of our two UAVs in real JSBSim (the figures of aircraft/README.md)."""
import math

import pytest

from modpilot.sitl import FlightDynamics
from modpilot.sitl.flight_test import hold, measure, response, stall_and_impact

TYPES = ["uav_type1", "uav_type2"]


@pytest.fixture(scope="module")
def figures():
    return {name: measure(name) for name in TYPES}


@pytest.mark.parametrize("name", TYPES)
def test_trims_at_the_papers_start_and_holds_hands_off_for_60_s(name):
    fdm = FlightDynamics(name)
    alt_ft, hdg_deg = hold(fdm, seconds=60.0)
    assert 0.05 < fdm.trim.throttle_norm < 0.95  # with margin both ways
    assert alt_ft < 300.0
    assert hdg_deg < 5.0


@pytest.mark.parametrize("name", TYPES)
def test_every_control_has_the_right_sign(name):
    fdm = FlightDynamics(name)
    right_stick = response(fdm, aileron_norm=0.5)
    assert right_stick["dphi_deg"] > 5.0 and right_stick["p_dps"] > 0
    back_stick = response(fdm, elevator_norm=-0.3)  # -: stick back
    assert back_stick["dtheta_deg"] > 3.0
    right_pedal = response(fdm, rudder_norm=0.5)
    assert right_pedal["dpsi_deg"] > 2.0
    full_throttle = response(fdm, throttle_norm=1.0)
    assert full_throttle["du_fps"] > 1.0
    idle = response(fdm, throttle_norm=0.0)
    assert idle["du_fps"] < -1.0


@pytest.mark.parametrize("name", TYPES)
def test_stalls_spins_and_hits_the_ground_without_nan(name):
    result = stall_and_impact(FlightDynamics(name))
    assert result["peak_alpha_deg"] > 20.0  # well past the ~14 deg stall
    assert not math.isnan(result["impact_s"])  # it reached the ground
    assert result["min_alt_m"] > -50.0  # the ground took it: no falling through


def test_the_two_types_differ_measurably(figures):
    one, two = figures["uav_type1"], figures["uav_type2"]
    assert one.engines == 1 and two.engines == 2
    assert two.roll_rate_dps > 2.0 * one.roll_rate_dps
    assert two.thrust_to_weight > 1.2 * one.thrust_to_weight
    assert one.ixx_slug_ft2 > 3.0 * two.ixx_slug_ft2
    assert one.climb_rate_fpm > 1000 and two.climb_rate_fpm > 1000
