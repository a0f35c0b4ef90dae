import math

import pytest

from modpilot.companion.geometry import ned_offset_m
from modpilot.sitl import Envelope, Manoeuvre, ScenarioError, Segment, Target
from modpilot.sitl.state import FT_TO_M


def fly(target, seconds, dt=0.2):
    s = target.state()
    for _ in range(round(seconds / dt)):
        s = target.step(dt)
    return s


def test_straight_and_level_holds_heading_and_speed():
    t = Target(Manoeuvre("straight"))
    start = t.reset(4.5, 3.5, 7620.0, math.radians(30.0), 100.0)
    end = fly(t, 100.0)
    n, e, d = ned_offset_m(start.lat_deg, start.lon_deg, start.alt_m, end.lat_deg, end.lon_deg, end.alt_m)
    assert math.hypot(n, e) == pytest.approx(10_000.0, rel=1e-4)
    assert math.degrees(math.atan2(e, n)) == pytest.approx(30.0, abs=0.01)
    assert end.psi_rad == pytest.approx(math.radians(30.0), abs=1e-12)
    assert end.alt_m == 7620.0 and end.phi_rad == 0.0


def test_turn_starts_on_time_runs_at_rate_and_stops_after_turn_deg():
    t = Target(Manoeuvre("turn", start_s=10.0, rate_deg_s=2.0, turn_deg=90.0))
    t.reset(4.5, 3.5, 7620.0, 0.0, 100.0)
    assert math.degrees(fly(t, 10.0).psi_rad) == pytest.approx(0.0, abs=1e-9)
    during = fly(t, 20.0)
    assert math.degrees(during.psi_rad) == pytest.approx(40.0, abs=1e-6)
    assert during.phi_rad > 0  # banked right in a right turn
    after = fly(t, 100.0)
    assert math.degrees(after.psi_rad) == pytest.approx(90.0, abs=0.5)
    assert after.phi_rad == 0.0


def test_s_turn_reverses_every_reverse_s():
    t = Target(Manoeuvre("s-turn", start_s=0.0, rate_deg_s=1.0, reverse_s=20.0))
    t.reset(4.5, 3.5, 7620.0, 0.0, 100.0)
    assert math.degrees(fly(t, 20.0).psi_rad) == pytest.approx(20.0, abs=1e-6)
    assert math.degrees(fly(t, 20.0).psi_rad) % 360 == pytest.approx(0.0, abs=1e-6)


def test_restart_manoeuvre_counts_from_now():
    t = Target(Manoeuvre("straight"))
    t.reset(4.5, 3.5, 7620.0, 0.0, 100.0)
    fly(t, 50.0)
    t.restart_manoeuvre(Manoeuvre("turn", start_s=5.0, rate_deg_s=3.0, turn_deg=30.0))
    assert fly(t, 5.0).psi_rad == pytest.approx(0.0, abs=1e-12)
    assert math.degrees(fly(t, 20.0).psi_rad) == pytest.approx(30.0, abs=0.7)


def test_unknown_manoeuvre_kind_is_an_error():
    with pytest.raises(ScenarioError, match="expected one of"):
        Manoeuvre("loop")


# ------------------------------------------------------------------ segments


def test_a_left_segment_turns_left_at_its_rate_and_banks_left():
    t = Target([Segment(turn_rate_deg_s=-2.0)])
    t.reset(4.5, 3.5, 7620.0, math.radians(90.0), 100.0)
    s = fly(t, 10.0)
    assert math.degrees(s.psi_rad) == pytest.approx(70.0, abs=1e-9)
    assert s.phi_rad < 0 and s.r_rps < 0


def test_a_climb_segment_climbs_at_its_rate_with_the_flight_path_as_pitch():
    t = Target([Segment(20.0, climb_rate_fps=10.0), Segment()])
    start = t.reset(4.5, 3.5, 7620.0, 0.0, 100.0)
    during = fly(t, 10.0)
    assert (during.alt_m - start.alt_m) / FT_TO_M == pytest.approx(100.0, abs=1e-6)
    assert during.vd_mps == pytest.approx(-10.0 * FT_TO_M, abs=1e-12)
    assert during.theta_rad == pytest.approx(math.asin(10.0 * FT_TO_M / 100.0), abs=1e-12)
    assert math.hypot(during.vn_mps, during.ve_mps, during.vd_mps) == pytest.approx(100.0, abs=1e-9)
    after = fly(t, 30.0)  # 20 s of climbing, then level
    assert (after.alt_m - start.alt_m) / FT_TO_M == pytest.approx(200.0, abs=1e-6)
    assert after.vd_mps == 0.0 and after.theta_rad == 0.0


def test_the_last_segment_lasts_to_the_end_of_the_flight():
    t = Target([Segment(10.0), Segment(5.0, turn_rate_deg_s=1.0)])
    t.reset(4.5, 3.5, 7620.0, 0.0, 100.0)
    assert math.degrees(fly(t, 10.0).psi_rad) == pytest.approx(0.0, abs=1e-12)
    assert math.degrees(fly(t, 100.0).psi_rad) == pytest.approx(100.0, abs=1e-6)  # 5 s "long", still turning
    assert t.segment_at(1e6) == Segment(5.0, turn_rate_deg_s=1.0)


def test_speed_ramps_toward_the_segment_speed_at_the_bounded_acceleration():
    t = Target([Segment(speed_fps=400.0)], Envelope(acceleration_mps2=5.0 * FT_TO_M))
    t.reset(4.5, 3.5, 7620.0, 0.0, 300.0 * FT_TO_M)
    assert fly(t, 10.0).tas_mps / FT_TO_M == pytest.approx(350.0, abs=1e-9)
    assert fly(t, 10.0).tas_mps / FT_TO_M == pytest.approx(400.0, abs=1e-9)
    assert fly(t, 30.0).tas_mps / FT_TO_M == pytest.approx(400.0, abs=1e-9)  # holds there


def test_a_segment_without_a_speed_keeps_the_speed():
    t = Target([Segment(10.0, speed_fps=350.0), Segment(turn_rate_deg_s=1.0)])
    t.reset(4.5, 3.5, 7620.0, 0.0, 300.0 * FT_TO_M)
    assert fly(t, 60.0).tas_mps / FT_TO_M == pytest.approx(350.0, abs=1e-9)


def test_climbing_stops_at_the_ceiling_and_descending_at_the_floor():
    envelope = Envelope(floor_m=7000.0, ceiling_m=7700.0)
    t = Target([Segment(100.0, climb_rate_fps=20.0), Segment(climb_rate_fps=-20.0)], envelope)
    t.reset(4.5, 3.5, 7620.0, 0.0, 150.0)
    s = fly(t, 100.0)
    assert s.alt_m == 7700.0 and s.vd_mps == 0.0 and s.theta_rad == 0.0
    s = fly(t, 200.0)
    assert s.alt_m == 7000.0 and s.vd_mps == 0.0
    assert t.reset(4.5, 3.5, 9000.0, 0.0, 150.0).alt_m == 7700.0  # placed inside the envelope


def test_manoeuvres_become_segments():
    assert Manoeuvre("turn", start_s=30.0, rate_deg_s=1.5, turn_deg=90.0).segments() == (
        Segment(30.0), Segment(60.0, 1.5), Segment())
    legs = Manoeuvre("s-turn", start_s=0.0, rate_deg_s=2.0, reverse_s=20.0).segments()
    assert sum(s.duration_s for s in legs[:-1]) >= 10 * 3600  # alternating for hours
    assert [s.turn_rate_deg_s for s in legs[:4]] == [2.0, -2.0, 2.0, -2.0]
    with pytest.raises(ScenarioError, match="start_s"):
        Manoeuvre("turn", start_s=-1.0)


def test_bad_segments_are_errors():
    with pytest.raises(ScenarioError, match="duration_s"):
        Segment(0.0)
    with pytest.raises(ScenarioError, match="speed_fps"):
        Segment(speed_fps=-5.0)
    with pytest.raises(ScenarioError, match="non-empty list"):
        Target([])
    with pytest.raises(ScenarioError, match="floor"):
        Envelope(floor_m=5000.0, ceiling_m=4000.0)
