import math

import pytest

from companion.geometry import ned_offset_m
from sitl import Manoeuvre, ScenarioError, Target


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
