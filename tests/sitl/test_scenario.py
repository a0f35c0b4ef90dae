"""Scenario files as distributions: ranges, choices, placement, errors (sitl.scenario, sitl.sampling)."""
import copy
import math

import numpy as np
import pytest

from modpilot.companion.geometry import ned_offset_m, relative_geometry
from modpilot.sitl import ScenarioError, Segment, Target, World, load_scenario, parse_scenario, scenario_data
from modpilot.sitl.state import FT_TO_M


def base(**target):
    data = {
        "name": "test",
        "own_ship": {"lat_deg": 4.5, "lon_deg": 3.5, "alt_ft": 25000.0, "u_fps": 500.0},
        "target": {"range_km": 8.0, "bearing_deg": 0.0, "heading_deg": 0.0, "speed_fps": 300.0},
    }
    data["target"].update(target)
    return data


def draw(data, seed):
    return parse_scenario(data, "test.toml").draw(np.random.default_rng(seed))


RANGED = base(range_km=[4.0, 12.0], speed_fps=[250.0, 450.0], segments=[
    {"duration_s": [20.0, 120.0], "turn_rate_deg_s": [-3.0, 3.0], "climb_rate_fps": [-20, 20], "speed_fps": [250, 450]},
    {"turn_rate_deg_s": 0.0},
])
RANGED["own_ship"].update(alt_ft=[15000.0, 35000.0], heading_deg=[0.0, 360.0])


def test_ranges_are_drawn_within_their_bounds_and_recorded():
    for seed in range(50):
        d = draw(RANGED, seed)
        v = d.values
        assert 15000 <= v["own_ship.alt_ft"] <= 35000 and d.own_ship.alt_m == v["own_ship.alt_ft"] * FT_TO_M
        assert 0 <= v["own_ship.heading_deg"] <= 360
        assert 4.0 <= v["target.range_km"] <= 12.0 and d.target.range_m == v["target.range_km"] * 1000
        assert 250 <= v["target.speed_fps"] <= 450
        first = d.target.segments[0]
        assert 20 <= first.duration_s <= 120 and -3 <= first.turn_rate_deg_s <= 3
        assert -20 <= first.climb_rate_fps <= 20 and 250 <= first.speed_fps <= 450
        assert first.turn_rate_deg_s == v["target.segments[0].turn_rate_deg_s"]
        assert d.target.segments[1] == Segment(math.inf, 0.0, 0.0, None)
        assert "own_ship.lat_deg" not in v  # a fixed number draws nothing


def test_the_same_seed_draws_the_same_whatever_the_order_of_the_file():
    reordered = copy.deepcopy(RANGED)
    reordered["target"] = dict(reversed(list(reordered["target"].items())))
    reordered["own_ship"] = dict(reversed(list(reordered["own_ship"].items())))
    assert draw(RANGED, 7).values == draw(RANGED, 7).values == draw(reordered, 7).values
    assert draw(RANGED, 7).values != draw(RANGED, 8).values


def test_a_scenario_without_ranges_leaves_the_generator_untouched():
    rng = np.random.default_rng(3)
    before = copy.deepcopy(rng.bit_generator.state)
    d = load_scenario("track").draw(rng)
    assert rng.bit_generator.state == before and d.values == {}


def test_integer_fields_draw_integers():
    data = base()
    data["atmosphere"] = {"turbulence": {"severity": [1, 3]}}
    seen = {draw(data, seed).atmosphere.turbulence.severity for seed in range(40)}
    assert seen == {1, 2, 3}


CHOICE = base(segments={"choice": [
    {"name": "left", "weight": 2.0, "segments": [{"turn_rate_deg_s": [-3.0, -1.0]}]},
    {"name": "straight", "segments": [{"turn_rate_deg_s": 0.0}]},
    {"name": "climb", "segments": [{"duration_s": 30.0, "climb_rate_fps": 10.0}, {}]},
]})


def test_a_choice_picks_every_option_by_weight_and_records_its_name():
    names = [draw(CHOICE, seed).values["target.segments"] for seed in range(400)]
    counts = {n: names.count(n) for n in ("left", "straight", "climb")}
    assert all(counts.values())
    assert counts["left"] == pytest.approx(200, abs=40)  # weight 2 of 4
    d = next(draw(CHOICE, s) for s in range(50) if draw(CHOICE, s).values["target.segments"] == "left")
    assert -3 <= d.target.segments[0].turn_rate_deg_s <= -1


def test_noise_comes_on_top_of_the_drawn_start():
    data = copy.deepcopy(RANGED)
    data["own_ship"]["noise"] = {"alt_ft": [-5.0, 5.0]}
    scenario = parse_scenario(data, "test.toml")
    world = World("uav_type1", scenario)
    world.reset(seed=4, noise_scale=10.0)
    drawn_m = world.drawn["own_ship.alt_ft"] * FT_TO_M
    assert world.start.alt_m != drawn_m and abs(world.start.alt_m - drawn_m) <= 50 * FT_TO_M
    assert world.draw.own_ship.alt_m == drawn_m  # the target is placed from the drawn start


@pytest.mark.parametrize("change, match", [
    (lambda d: d["target"].update(speed_kts=300.0), r"test.toml: unknown field\(s\) target.speed_kts.*Did you mean"),
    (lambda d: d["target"].update(range_km=[12.0, 4.0]), r"test.toml: field target.range_km = \[12.0, 4.0\]: expected a range \[lo, hi\] with lo <= hi"),
    (lambda d: d["target"].update(range_km=[4.0, 8.0, 12.0]), r"target.range_km.*expected a number or a range"),
    (lambda d: d["target"].update(range_km="far"), r"target.range_km = 'far'"),
    (lambda d: d["target"].update(range_km=True), r"target.range_km = True"),
    (lambda d: d["target"].update(speed_fps=[0.0, 100.0]), r"target.speed_fps.*expected values > 0"),
    (lambda d: d["target"].update(relative_bearing_deg=10.0), r"target.bearing_deg and target.relative_bearing_deg: expected exactly one"),
    (lambda d: d["target"].update(aspect_deg=10.0), r"target.heading_deg and target.aspect_deg: expected exactly one"),
    (lambda d: d["target"].pop("heading_deg"), r"missing field target.heading_deg \(or target.aspect_deg\)"),
    (lambda d: d["target"].update(manoeuvre={"kind": "straight"}, segments=[{}]), r"exactly one"),
    (lambda d: d["target"].update(segments=[{"turn_rate_deg_s": 1.0}, {}]), r"missing field target.segments\[0\].duration_s"),
    (lambda d: d["target"].update(segments=[{"duration_s": 10, "turn_rate": 1.0}, {}]), r"unknown field\(s\) target.segments\[0\].turn_rate"),
    (lambda d: d["target"].update(segments={"choice": [{"name": "a", "segments": [{}]}, {"name": "a", "segments": [{}]}]}), r"target.segments.choice\[1\].name = 'a'"),
    (lambda d: d["target"].update(segments={"choice": [{"name": "a", "weight": 0, "segments": [{}]}]}), r"weight > 0"),
    (lambda d: d["target"].update(segments={"pick": []}), r"unknown field\(s\) target.segments.pick"),
    (lambda d: d["target"].update(floor_ft=[20000.0, 30000.0], ceiling_ft=25000.0), r"floor below the ceiling"),
    (lambda d: d["target"].update(manoeuvre={"kind": "loop"}), r"test.toml: target.manoeuvre: .*expected one of"),
    (lambda d: d["own_ship"].update(alt_ft=[20000.0, 120000.0]), r"test.toml: own_ship: .*alt_m"),
    (lambda d: d.update(atmosphere={"turbulence": {"severity": 9}}), r"atmosphere.turbulence.severity = 9: expected an index 0..7"),
    (lambda d: d.update(atmosphere={"turbulence": {"severity": 2.5}}), r"severity = 2.5: expected an integer"),
    (lambda d: d.update(atmosphere={"wind_speed": 10}), r"unknown field\(s\) atmosphere.wind_speed\b"),
])
def test_bad_scenarios_are_errors_naming_the_file_and_the_field(change, match):
    data = base()
    change(data)
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(data, "test.toml")


def test_overlapping_gusts_are_an_error_when_drawn():
    data = base()
    data["atmosphere"] = {"gusts": {"interval_s": 3.0, "rise_s": 2.0, "fade_s": 2.0}}
    with pytest.raises(ScenarioError, match="interval_s = 3 s: expected 0 .* or at least"):
        draw(data, 0)


def test_scenario_data_merged_and_parsed_is_the_suite_loaders_path():
    data = scenario_data("track-any")
    data["target"]["segments"] = [{"turn_rate_deg_s": -2.0}]
    scenario = parse_scenario(data, "track-any + overrides")
    d = scenario.draw(np.random.default_rng(0))
    assert d.target.segments == (Segment(turn_rate_deg_s=-2.0),) and "target.segments" not in d.values
    assert scenario_data("track") == scenario_data(load_scenario("track").source)


# ------------------------------------------------------------------ relative placement
@pytest.mark.parametrize("lat_deg, bearing_deg", [(4.5, 0.0), (4.5, 123.0), (60.0, 80.0), (-35.0, 250.0)])
def test_aspect_zero_puts_the_own_ship_dead_astern_the_target_flying_away_along_the_los(lat_deg, bearing_deg):
    data = base(range_km=100.0, bearing_deg=bearing_deg, aspect_deg=0.0)
    del data["target"]["heading_deg"]
    data["own_ship"]["lat_deg"] = lat_deg
    d = draw(data, 0)
    t = d.target
    own = d.own_ship
    # In the target's horizontal plane the own-ship lies dead astern (the 3-D line of
    # sight dips by range / 2R below it: 0.45 deg at 100 km).
    n, e, _ = ned_offset_m(t.lat_deg, t.lon_deg, t.alt_m, own.lat_deg, own.lon_deg, own.alt_m)
    tail = (t.heading_rad + math.pi) % (2 * math.pi)
    off = (math.atan2(e, n) - tail + math.pi) % (2 * math.pi) - math.pi
    assert math.degrees(off) == pytest.approx(0.0, abs=0.01)
    target = Target()
    start = target.reset(t.lat_deg, t.lon_deg, t.alt_m, t.heading_rad, t.speed_mps)
    assert math.degrees(relative_geometry(_point(own), start).aspect_angle_rad) < 0.5
    after = target.step(10.0)  # flying away: the range opens by the distance flown
    opened = relative_geometry(_point(own), after).distance_m - relative_geometry(_point(own), start).distance_m
    assert opened == pytest.approx(t.speed_mps * 10.0, rel=1e-4)


def test_a_positive_aspect_puts_the_own_ship_off_the_targets_left():
    data = base(aspect_deg=90.0)
    del data["target"]["heading_deg"]
    d = draw(data, 0)
    assert math.degrees(d.target.heading_rad) == pytest.approx(270.0, abs=0.01)  # LOS north, target flies west
    g = relative_geometry(_point(d.own_ship), _target_state(d))
    assert math.degrees(g.aspect_angle_rad) == pytest.approx(90.0, abs=0.01)


def test_relative_bearing_counts_from_the_own_ships_drawn_heading():
    data = base(relative_bearing_deg=20.0)
    del data["target"]["bearing_deg"]
    data["own_ship"]["heading_deg"] = [90.0, 110.0]
    for seed in range(5):
        d = draw(data, seed)
        heading = d.values["own_ship.heading_deg"]
        n, e, _ = ned_offset_m(d.own_ship.lat_deg, d.own_ship.lon_deg, d.own_ship.alt_m,
                               d.target.lat_deg, d.target.lon_deg, d.target.alt_m)
        assert math.degrees(math.atan2(e, n)) == pytest.approx(heading + 20.0, abs=0.01)
        assert math.hypot(n, e) == pytest.approx(8000.0, rel=1e-3)


def _point(ic):
    return Target().reset(ic.lat_deg, ic.lon_deg, ic.alt_m, ic.psi_rad, ic.tas_mps)


def _target_state(d):
    t = d.target
    return Target().reset(t.lat_deg, t.lon_deg, t.alt_m, t.heading_rad, t.speed_mps)


def test_a_repeated_segment_list_draws_each_copy_afresh_and_checks_its_fields():
    data = scenario_data("track-any")
    weave = [{"duration_s": [10.0, 30.0], "turn_rate_deg_s": [2.0, 4.0]},
             {"duration_s": [10.0, 30.0], "turn_rate_deg_s": [-4.0, -2.0]}]
    data["target"]["segments"] = [{"duration_s": 5.0}, {"repeat": 3, "segments": weave}, {"turn_rate_deg_s": 0.0}]
    draw = parse_scenario(data, "weave").draw(np.random.default_rng(2))
    segments = draw.target.segments
    assert len(segments) == 8 and segments[0].duration_s == 5.0 and segments[-1].turn_rate_deg_s == 0.0
    rates = [s.turn_rate_deg_s for s in segments[1:-1]]
    assert all(2 <= abs(r) <= 4 for r in rates) and len(set(rates)) == 6  # each copy its own draw
    assert [r > 0 for r in rates] == [True, False] * 3
    assert "target.segments[6].turn_rate_deg_s" in draw.values
    for bad, message in [({"repeat": 0, "segments": weave}, r"repeat = 0: expected a count 1\.\.1000"),
                         ({"repeat": 2, "segments": [{"turn_rate_deg_s": 1.0}]}, r"missing field .*duration_s"),
                         ({"repeat": 2, "segment": weave}, r"unknown field\(s\) target\.segments\[0\]\.segment;")]:
        data["target"]["segments"] = [bad]
        with pytest.raises(ScenarioError, match=message):
            parse_scenario(data, "bad weave")
