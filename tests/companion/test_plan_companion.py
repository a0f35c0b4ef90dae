"""A mission plan flown end to end: the SITL and the companion as two real processes talking MAVLink on
loopback, the plan's status over real zenoh. ``--plan FILE`` uploads and starts it; with no flags the companion
flies a plan a ground station started; a plan the vehicle refuses stops the companion with the vehicle's reason."""
import json
import math
import subprocess
import sys
import time

import pytest
import zenoh

from modpilot.companion.status import default_endpoint, make_config
from modpilot.mavlink_defs import modpilot as mav
from modpilot.mavlink_defs.tlog import read_tlog
from modpilot.sitl.target import offset_lat_lon_deg

from tests.mavtools import MavPeer, SitlProcess
from tests.sitl.test_mission_protocol import _item, _upload, _where

pytestmark = pytest.mark.slow


def _companion(instance, *args):
    return subprocess.Popen([sys.executable, "-m", "modpilot", "companion", "--instance", str(instance), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wpl(path, rows):
    path.write_text("QGC WPL 110\n" + "".join("\t".join(str(v) for v in (i, 0, *row, 1)) + "\n"
                                              for i, row in enumerate(rows)))
    return path


def _ahead(lat, lon, heading_rad, distance_m, bearing_deg=0.0):
    b = heading_rad + math.radians(bearing_deg)
    return offset_lat_lon_deg(lat, lon, 0.0, distance_m * math.cos(b), distance_m * math.sin(b))


def test_a_plan_file_is_uploaded_started_and_flown_item_by_item_with_its_status_over_zenoh(tmp_path):
    # the track scenario starts at 4.5 N, 3.5 E heading north: a waypoint 6 km ahead and to the right, a
    # loiter of 30 s 10 km north, home
    wp = _ahead(4.5, 3.5, 0.0, 6000.0, 40.0)
    loiter = _ahead(4.5, 3.5, 0.0, 10000.0)
    plan = _wpl(tmp_path / "plan.waypoints", [(3, 16, 0, 0, 0, 0, *wp, 200), (3, 19, 30, 0, -2500, 0, *loiter, 0),
                                              (2, 20, 0, 0, 0, 0, 0, 0, 0)])
    events, statuses = [], []
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep", "--tlog", str(tmp_path / "f.tlog")) as sitl:
        inst = sitl.instance
        conf = make_config(inst, connect=default_endpoint(inst))
        conf.insert_json5("connect/exit_on_failure", "false")  # the companion is not up yet: retry
        conf.insert_json5("connect/timeout_ms", "-1")
        proc = _companion(inst, "--plan", str(plan), "--lockstep", "--zenoh-wait", "10", "--summary-json",
                          str(tmp_path / "c.json"))
        with zenoh.open(conf) as session:
            session.declare_subscriber(f"modpilot/uav{inst}/mission/events",
                                       lambda s: events.append(json.loads(s.payload.to_string())))
            session.declare_subscriber(f"modpilot/uav{inst}/mission/status",
                                       lambda s: statuses.append(json.loads(s.payload.to_string())))
            out, err = proc.communicate(timeout=240)
            time.sleep(0.5)
        sitl.stop()
    assert proc.returncode == 0, out + err
    assert "uploaded (3 items) and started" in out and "item 2 (return) reached" in out, out
    kinds = [e["event"] for e in events]
    assert kinds[0] == "started" and events[0]["items"] == ["waypoint", "loiter", "return"]
    flown = [(e["seq"], e["item_kind"], e["module"]) for e in events if e["event"] == "item"]
    assert flown == [(0, "waypoint", "goto"), (1, "loiter", "loiter"), (2, "return", "return")]
    assert [e["seq"] for e in events if e["event"] == "reached"] == [0, 1, 2] and kinds[-1] == "plan_complete"
    reached = [e["t_ms"] for e in events if e["event"] == "reached"]
    assert reached[1] - reached[0] > 30_000  # the loiter held its 30 s once on its circle
    seen = {(s.get("item"), s.get("item_kind"), s["active_module"]) for s in statuses}
    assert {(0, "waypoint", "goto"), (1, "loiter", "loiter")} <= seen and statuses[-1]["phase"] == "succeeded"
    # the vehicle's own record: the items reached as it judged them, the plan in AUTO
    record = [m for _, m in read_tlog(tmp_path / "f.tlog")]
    assert [m.seq for m in record if m.get_type() == "MISSION_ITEM_REACHED"] == [0, 1, 2]
    assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and m.custom_mode == 10 for m in record)


def test_with_no_flags_the_companion_flies_the_plan_a_ground_station_started(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep") as sitl, MavPeer(sitl.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()
        lat, lon, heading, alt = _where(gcs)
        wp = _ahead(lat, lon, heading, 5000.0, -30.0)
        assert _upload(gcs, [_item(0, mav.MAV_CMD_NAV_WAYPOINT, *wp, alt=alt),
                             _item(1, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=mav.MAV_FRAME_MISSION)]) == 0
        gcs.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0))
        gcs.recv(2.0, until=lambda m: m.get_type() == "COMMAND_ACK")
        proc = _companion(sitl.instance, "--lockstep", "--no-zenoh")
        out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, out + err
    assert "flying its plan of 2 items (waypoint, return) in the auto mode" in out
    assert "item 0 (waypoint) reached" in out and "item 1 (return) reached" in out


def test_a_plan_the_vehicle_refuses_stops_the_companion_with_its_reason(tmp_path):
    plan = _wpl(tmp_path / "bad.waypoints", [(3, 16, 0, 0, 0, 0, 4.55, 3.5, 0), (3, 22, 0, 0, 0, 0, 4.6, 3.5, 100)])
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep") as sitl:
        proc = _companion(sitl.instance, "--plan", str(plan), "--lockstep", "--no-zenoh")
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, out + err
    assert ("error: the vehicle refused the plan at item 1 (command 22): MISSION_ACK MAV_MISSION_UNSUPPORTED (its "
            "plan is unchanged)") in err, err
    bad_file = tmp_path / "nope.waypoints"
    bad_file.write_text("QGC WPL 110\n0 0 3 16\n")
    proc = _companion(99, "--plan", str(bad_file), "--no-zenoh", "--connect-timeout", "1")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "line 2 has 4 fields: expected 12" in err and "waiting" not in out, out + err
