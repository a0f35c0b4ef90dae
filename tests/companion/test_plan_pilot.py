"""The companion's side of a mission plan, without a vehicle: waypoint files, plan graphs, the points and
speeds the items fly, the virtual targets (companion.plan_client, plan_pilot, plan_flight)."""
import math
import re

import pytest

from modpilot.companion.contract import ModuleError
from modpilot.companion.geometry import relative_geometry
from modpilot.companion.plan_client import KINDS, PlanEntry, PlanFileError, read_waypoints
from modpilot.companion.plan_flight import LOOKAHEAD_M, PointTarget, item_target
from modpilot.companion.plan_pilot import PlanPilot, load_plan_graph
from modpilot.modules import MODULES_DIR
from modpilot.sitl import plan as vehicle_plan

DEMO_PLAN = MODULES_DIR / "plans" / "demo.waypoints"
HOME = (4.5, 3.5, 7620.0)


def test_the_shipped_demo_plan_reads_as_two_waypoints_a_follow_and_a_return():
    entries = read_waypoints(DEMO_PLAN)
    assert [e.kind for e in entries] == ["waypoint", "waypoint", "follow", "return"]
    assert [e.seq for e in entries] == [0, 1, 2, 3] and entries[2].param1 == 2.0
    assert entries[0].lat_deg == pytest.approx(4.635) and entries[0].frame == 3
    # every item the vehicle accepts, as the vehicle checks it
    for e in entries:
        item = vehicle_plan.PlanItem(e.command, e.frame, e.param1, e.param2, e.param3, e.param4, e.x, e.y, e.z)
        assert vehicle_plan.check_item(item, HOME[2]) == 0, e


def test_the_companion_and_the_vehicle_name_the_item_kinds_alike():
    assert KINDS == vehicle_plan.KINDS


@pytest.mark.parametrize("text, says", [
    ("QGC WPL 120\n", "line 1 is 'QGC WPL 120': expected 'QGC WPL 110'"),
    ("", "line 1 is 'missing'"),
    ("QGC WPL 110\n0 0 3 16 0 0 0 0 4.6 3.5 0\n", "line 2 has 11 fields: expected 12"),
    ("QGC WPL 110\n0 0 3 sixteen 0 0 0 0 4.6 3.5 0 1\n", "line 2: invalid literal"),
    ("QGC WPL 110\n0 0 3 16 0 0 0 0 nan 3.5 0 1\n", "line 2: latitude, longitude and altitude must be numbers"),
    ("QGC WPL 110\n\n", "no items after"),
])
def test_a_bad_waypoint_file_names_its_line_and_what_was_expected(tmp_path, text, says):
    path = tmp_path / "plan.waypoints"
    path.write_text(text)
    with pytest.raises(PlanFileError, match=re.escape(says)):
        read_waypoints(path)
    with pytest.raises(PlanFileError, match="cannot read plan"):
        read_waypoints(tmp_path / "none.waypoints")


@pytest.mark.parametrize("aircraft, graph", [("uav_type1", "type1-plan.toml"), ("uav_type2", "type2-plan.toml")])
def test_the_shipped_plan_graphs_name_a_module_per_item_kind_and_refer_to_the_default_chain(aircraft, graph):
    g = load_plan_graph(MODULES_DIR / graph)
    assert g.aircraft == aircraft
    assert {k: s.name for k, s in g.points.items()} == {"waypoint": "goto", "loiter": "loiter", "return": "return"}
    assert [s.name for s in g.follow] == ["pursuit-approach", "pursuit-track"]  # the type's default graph's chain


@pytest.mark.parametrize("text, says", [
    ('follow = "type1.toml"\n[items.waypoint]\nname = "goto"\npath = "baseline/point-stabilised"\n',
     "expected [items.waypoint], [items.loiter] and [items.return]"),
    ('follow = "type1.toml"\n' + "".join(f'[items.{k}]\nname = "{k}"\npath = "baseline/point-stabilised"\n'
                                          for k in ("waypoint", "loiter", "return", "land")),
     "unknown item kind(s) ['land']"),
    ("".join(f'[items.{k}]\nname = "{k}"\npath = "baseline/point-stabilised"\n' for k in ("waypoint", "loiter",
                                                                                          "return")),
     "expected follow = "),
    ('aircraft = "uav_type2"\nfollow = "type1.toml"\n' + "".join(
        f'[items.{k}]\nname = "{k}"\npath = "baseline/point-stabilised"\n' for k in ("waypoint", "loiter", "return")),
     "made for uav_type2, its follow graph type1.toml for uav_type1"),
])
def test_a_bad_plan_graph_says_what_it_lacks(tmp_path, text, says):
    path = tmp_path / "plan.toml"
    path.write_text(text)
    with pytest.raises(ModuleError, match=re.escape(says)):
        load_plan_graph(path)


def _entry(seq, kind, lat=0.0, lon=0.0, z=0.0, p1=0.0, p2=0.0, p3=0.0, frame=6):
    command = {"waypoint": 16, "loiter": 19, "return": 20, "change_speed": 178, "follow": 32}[kind]
    return PlanEntry(seq, frame, command, p1, p2, p3, 0.0, int(round(lat * 1e7)), int(round(lon * 1e7)), z)


def test_each_item_flies_to_the_point_the_vehicle_judges_it_by_at_the_speed_in_force():
    entries = [_entry(0, "change_speed", p2=120.0, frame=2), _entry(1, "waypoint", 4.6, 3.5, 300.0),
               _entry(2, "follow", p1=2.0, frame=2), _entry(3, "loiter", 4.7, 3.6, 7000.0, p1=30.0, frame=5),
               _entry(4, "return", frame=2)]
    pilot = PlanPilot(load_plan_graph(MODULES_DIR / "type1-plan.toml"), entries, HOME)
    progress = vehicle_plan.PlanProgress(tuple(vehicle_plan.PlanItem(
        e.command, e.frame, e.param1, e.param2, e.param3, e.param4, e.x, e.y, e.z) for e in entries), HOME)
    for seq in range(len(entries)):
        assert pilot.point(seq) == pytest.approx(progress.point(seq)), seq
    assert pilot.point(1)[2] == 7920.0 and pilot.point(3)[2] == 7000.0  # above home / above sea level
    assert [pilot.speed_at(s) for s in range(5)] == [None, 120.0, 120.0, 120.0, 120.0]
    assert pilot.flight_mode == "auto" and pilot.item == (0, "change_speed")
    events = pilot.update((1, 5, 3, 1), [0])
    assert events == [{"event": "reached", "seq": 0, "item_kind": "change_speed"}] and pilot.item == (1, "waypoint")
    assert pilot.update((5, 5, 5, 1), [0]) == [{"event": "plan_complete", "items": 5}] and pilot.done
    with pytest.raises(ValueError, match="a plan of no items"):
        PlanPilot(load_plan_graph(MODULES_DIR / "type1-plan.toml"), [], HOME)


def test_a_far_point_is_brought_within_the_lookahead_so_that_dz_is_the_height_to_fly():
    own = PointTarget(4.5, 3.5, 7000.0, vn_mps=150.0)
    far = (5.4, 3.5, 7620.0)  # 100 km north: the earth's curvature puts it ~800 m below the local level
    assert relative_geometry(own, PointTarget(*far)).dz_m < 0.0
    virtual = item_target("waypoint", far, 0.0, True, own)
    g = relative_geometry(own, virtual)
    assert math.hypot(g.dx_m, g.dy_m) == pytest.approx(LOOKAHEAD_M, rel=0.01)  # (a spherical earth's offset)
    assert g.dz_m == pytest.approx(620.0, abs=5.0) and abs(g.dy_m) < 1.0
    near = item_target("waypoint", (4.52, 3.5, 7620.0), 0.0, True, own)  # 2.2 km: the point itself
    assert (near.lat_deg, near.lon_deg) == (4.52, 3.5)
    # a loiter's carrot lies on the circle, ahead in its direction: clockwise from the south is to the west
    carrot = item_target("loiter", (4.53, 3.5, 7620.0), 3000.0, True, own)
    assert relative_geometry(own, carrot).dy_m < 0.0
    with pytest.raises(ValueError, match="item kind 'land'"):
        item_target("land", far, 0.0, True, own)
