import math

import pytest

from modpilot.companion.geometry import Geometry
from modpilot.companion.missions import CRASH, NEAR_MISS, OVERTAKE, SUCCESS, TIMEOUT, MissionError, load_mission


def geom(D_km=5.0, dz_m=0.0, AA_deg=10.0, bearing_deg=0.0, HCA_deg=0.0):
    return Geometry(dx_m=D_km * 1000, dy_m=0.0, dz_m=dz_m, pitch_to_target_rad=0.0,
                    heading_to_target_rad=math.radians(bearing_deg), distance_m=D_km * 1000,
                    aspect_angle_rad=math.radians(AA_deg), heading_cross_angle_rad=math.radians(HCA_deg))


def test_files_hold_the_papers_numbers_in_si():
    m1, m2 = load_mission("approach"), load_mission("track")
    assert m1.timeout_steps == 10_000 and m2.timeout_steps == 3_000
    assert m1.success["distance_m"] == 8000.0 and m2.success["distance_m"] == 2400.0
    assert m1.overtake_aspect_angle_rad == pytest.approx(math.radians(90))
    assert m2.overtake_aspect_angle_rad == pytest.approx(math.radians(110))
    assert (m1.curriculum.success_score, m1.curriculum.zone_start_m, m1.curriculum.zone_step_m) == (2500, 15000, 20)
    assert (m2.curriculum.success_score, m2.curriculum.zone_start_m, m2.curriculum.goal_m) == (500, 4600, 2400)


@pytest.mark.parametrize("kwargs, alt, theta_deg, steps, expected", [
    (dict(D_km=7.9, dz_m=300, bearing_deg=10), 7620, 2, 100, SUCCESS),     # Eq. (5) all four hold
    (dict(D_km=8.1, dz_m=300, bearing_deg=10), 7620, 2, 100, None),        # D too large
    (dict(D_km=7.9, dz_m=450, bearing_deg=10), 7620, 2, 100, None),        # d^z too large
    (dict(D_km=7.9, dz_m=-300, bearing_deg=25), 7620, 2, 100, None),       # heading error 25 deg
    (dict(D_km=7.9, dz_m=300, bearing_deg=10), 7620, 6, 100, None),        # pitch 6 deg
    (dict(D_km=7.9), 90, 0, 100, CRASH),                                   # Eq. (6) before success
    (dict(D_km=20, AA_deg=95), 7620, 0, 100, OVERTAKE),                    # Eq. (7)
    (dict(D_km=20), 7620, 0, 10_000, TIMEOUT),                             # Eq. (8) at exactly 10,000
    (dict(D_km=20), 7620, 0, 9_999, None),
])
def test_approach_conditions(kwargs, alt, theta_deg, steps, expected):
    m = load_mission("approach")
    assert m.termination(geom(**kwargs), alt, math.radians(theta_deg), 0.0, steps) == expected


def test_track_conditions_and_the_curriculum_zone():
    m = load_mission("track")
    ok = geom(D_km=2.3, AA_deg=45, bearing_deg=3)
    assert m.termination(ok, 7620, 0.0, 0.0, 10) == SUCCESS
    assert m.termination(geom(D_km=2.3, AA_deg=55, bearing_deg=3), 7620, 0, 0, 10) is None  # AA >= 50
    assert m.termination(geom(D_km=2.3, AA_deg=45, bearing_deg=6), 7620, 0, 0, 10) is None  # |h^t-psi| >= 5
    assert m.termination(geom(D_km=4.0, AA_deg=45, bearing_deg=3), 7620, 0, 0, 10) is None
    assert m.termination(geom(D_km=4.0, AA_deg=45, bearing_deg=3), 7620, 0, 0, 10, zone_m=4600) == SUCCESS
    assert m.termination(geom(AA_deg=105), 7620, 0, 0, 10) is None  # a slight overtake is allowed
    assert m.termination(geom(AA_deg=115), 7620, 0, 0, 10) == OVERTAKE
    assert m.termination(geom(), 7620, 0, 0, 3000) == TIMEOUT


def test_heading_error_wraps_across_north():
    m = load_mission("track")
    g = geom(D_km=2.0, AA_deg=10, bearing_deg=358)
    assert m.termination(g, 7620, 0.0, math.radians(2.0), 5) == SUCCESS


def test_bad_mission_files_name_file_and_field(tmp_path):
    with pytest.raises(MissionError, match="Did you mean 'track'"):
        load_mission("trak")
    text = open(load_mission("track").source).read()
    bad = tmp_path / "m.toml"
    bad.write_text(text.replace("aspect_angle_max_deg = 50.0", ""))
    with pytest.raises(MissionError, match=r"m.toml: missing field\(s\) success.aspect_angle_max_rad"):
        load_mission(bad)
    bad.write_text(text.replace("timeout_steps = 3000", 'timeout_steps = "long"'))
    with pytest.raises(MissionError, match="timeout_steps"):
        load_mission(bad)
    bad.write_text(text.replace("zone_hca_max_deg = 40.0", "zone_hca_max_deg = 40.0\nzone_hcaa = 1"))
    with pytest.raises(MissionError, match="unknown field.*step_rewards.zone_hcaa"):
        load_mission(bad)
    bad.write_text(text.replace('kind = "track"', 'kind = "loop"'))
    with pytest.raises(MissionError, match="kind"):
        load_mission(bad)
    # A user's copy with a changed threshold works without touching code.
    bad.write_text(text.replace("distance_km = 2.4", "distance_km = 3.0"))
    assert load_mission(bad).success["distance_m"] == 3000.0


# --------------------------------------------------------------------------- sustained variants
def _judge_run(judge, geometries, alt=7620.0, theta=0.0, psi=0.0):
    reasons = []
    for step, g in enumerate(geometries, start=1):
        reasons.append(judge.update(g, alt, theta, psi, step))
    return reasons


def test_track_hold_needs_the_condition_for_30_s_without_a_break():
    m = load_mission("track-hold")
    assert m.hold_s == 30.0 and m.hold_steps == 151  # 30 s of 0.2 s steps, both ends included
    ok = geom(D_km=2.0, AA_deg=20, bearing_deg=2)
    reasons = _judge_run(m.judge(), [ok] * 151)
    assert reasons[:150] == [None] * 150 and reasons[150] == SUCCESS
    # one step out of the condition (heading error 6 deg) restarts the clock
    broken = [ok] * 100 + [geom(D_km=2.0, AA_deg=20, bearing_deg=6)] + [ok] * 151
    reasons = _judge_run(m.judge(), broken)
    assert SUCCESS not in reasons[:251] and reasons[251] == SUCCESS
    with pytest.raises(ValueError, match="judge"):
        m.termination(ok, 7620, 0.0, 0.0, 1)


def test_track_hold_asks_for_the_altitude_and_fails_a_near_miss():
    m = load_mission("track-hold")
    judge = m.judge()
    assert judge.update(geom(D_km=2.0, AA_deg=20, dz_m=350), 7620, 0, 0, 1) is None
    assert judge.condition is False  # 350 m above: Eq. 11 holds, the altitude does not
    assert judge.update(geom(D_km=2.0, AA_deg=20, dz_m=250), 7620, 0, 0, 2) is None and judge.condition
    assert m.judge().update(geom(D_km=0.45, AA_deg=20), 7620, 0, 0, 1) == NEAR_MISS
    assert load_mission("track").termination(geom(D_km=0.45, AA_deg=20), 7620, 0, 0, 1) == SUCCESS  # the paper's


def test_approach_hold_overtake_counts_only_when_passing_close():
    m = load_mission("approach-hold")
    # a start ahead of the target (AA 170 deg) 60 km away is no overtake ...
    assert m.judge().update(geom(D_km=60, AA_deg=170), 7620, 0, 0, 1) is None
    # ... passing it within 5 km is
    assert m.judge().update(geom(D_km=4, AA_deg=120), 7620, 0, 0, 1) == OVERTAKE
    # the paper's approach fails the distant start at once
    assert load_mission("approach").termination(geom(D_km=60, AA_deg=170), 7620, 0, 0, 1) == OVERTAKE


def test_approach_hold_wants_the_targets_heading_for_10_s():
    m = load_mission("approach-hold")
    assert m.hold_steps == 51
    head_on = geom(D_km=7.0, AA_deg=60, HCA_deg=170, bearing_deg=5)  # Eq. 5 holds, pointing at its nose
    assert _judge_run(m.judge(), [head_on] * 60) == [None] * 60
    behind = geom(D_km=7.0, AA_deg=10, HCA_deg=5, bearing_deg=5)
    assert _judge_run(m.judge(), [behind] * 51)[-1] == SUCCESS


def test_optional_fields_are_checked(tmp_path):
    text = open(load_mission("track-hold").source).read()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("hold_s = 30.0", "hold_s = -1.0"))
    with pytest.raises(MissionError, match="hold_s"):
        load_mission(bad)
    bad.write_text(text.replace("separation_min_m = 500.0", "separation_min_m = 500.0\nseparation_max_m = 9.0"))
    with pytest.raises(MissionError, match="separation_max_m.*optionally"):
        load_mission(bad)
