"""The mission protocol of the SITL vehicle, over real UDP on loopback from another process: upload,
download, replace, clear, set current, partial and malformed uploads, an upload that stops halfway, and a
plan flown in AUTO to MISSION_ITEM_REACHED.
"""
import math

import pytest

from modpilot.mavlink_defs import modpilot as mav
from modpilot.mavlink_defs.modes import CustomMode, set_mode_params
from modpilot.sitl.services.missions import RETRIES, RETRY_S
from modpilot.sitl.target import offset_lat_lon_deg

from tests.mavtools import MavPeer, SitlProcess
from tests.sitl.test_ground_station import STREAMS, ack_of

pytestmark = pytest.mark.slow

GCS = (255, 190)
PLAN = mav.MAV_MISSION_TYPE_MISSION
REL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
QUIET = STREAMS | {"MISSION_CURRENT", "HOME_POSITION"}


def _kind(kind):
    return lambda m: m.get_type() == kind


def _ask(gcs, msg, until, seconds=3.0):
    gcs.send(msg)
    got = [m for m in gcs.recv(seconds, until=until) if m.get_type() not in QUIET or until(m)]
    assert got and until(got[-1]), f"no answer to {msg.get_type()}: got {[m.get_type() for m in got]}"
    return got


def _item(seq, command, lat=0.0, lon=0.0, alt=3000.0, p1=0.0, p2=0.0, p3=0.0, frame=REL):
    return mav.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, p1, p2, p3, 0.0,
                                                int(round(lat * 1e7)), int(round(lon * 1e7)), alt, PLAN)


def _upload(gcs, items) -> int:
    """Upload ``items`` as a ground station does (each sent when asked for); the MISSION_ACK's type."""
    got = _ask(gcs, mav.MAVLink_mission_count_message(1, 1, len(items), PLAN),
               lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"))
    for _ in range(3 * len(items)):
        if got[-1].get_type() != "MISSION_REQUEST_INT":
            return got[-1].type
        got = _ask(gcs, items[got[-1].seq], lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"))
    raise AssertionError(f"the upload of {len(items)} items did not end: {got[-1]}")


def _download(gcs) -> list:
    count = _ask(gcs, mav.MAVLink_mission_request_list_message(1, 1, PLAN), _kind("MISSION_COUNT"))[-1].count
    items = [_ask(gcs, mav.MAVLink_mission_request_int_message(1, 1, seq, PLAN), _kind("MISSION_ITEM_INT"))[-1]
             for seq in range(count)]
    gcs.send(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_ACCEPTED, PLAN))
    return items


def _fields(item) -> tuple:
    return (item.seq, item.frame, item.command, item.param1, item.param2, item.param3, item.x, item.y, item.z)


def _where(gcs):
    """(lat, lon, heading rad, relative alt m) of the own-ship now."""
    pos = gcs.recv(3.0, until=lambda m: m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == 1)[-1]
    return pos.lat * 1e-7, pos.lon * 1e-7, math.radians(pos.hdg / 100.0), pos.relative_alt / 1000.0


@pytest.fixture
def vehicle(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "4") as sitl, MavPeer(sitl.gcs_port, *GCS) as gcs:
        gcs.wait_for_vehicle()
        yield sitl, gcs


def test_upload_download_replace_and_clear_round_trip(vehicle):
    sitl, gcs = vehicle
    lat, lon, _, _ = _where(gcs)
    plan = [_item(0, mav.MAV_CMD_NAV_WAYPOINT, lat + 0.05, lon, p2=400.0),
            _item(1, mav.MAV_CMD_DO_CHANGE_SPEED, p1=0.0, p2=120.0, frame=mav.MAV_FRAME_MISSION),
            _item(2, mav.MAV_CMD_NAV_LOITER_TIME, lat + 0.05, lon + 0.05, p1=60.0, p3=-2500.0),
            _item(3, mav.MAV_CMD_DO_FOLLOW, p1=2.0, frame=mav.MAV_FRAME_MISSION),
            _item(4, mav.MAV_CMD_NAV_LOITER_TURNS, lat, lon + 0.05, p1=2.0),
            _item(5, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=mav.MAV_FRAME_MISSION)]
    assert _upload(gcs, plan) == mav.MAV_MISSION_ACCEPTED
    assert [_fields(i) for i in _download(gcs)] == [_fields(i) for i in plan]  # exactly what was uploaded
    # a ground station that reconnects (a new socket, a new source port) finds the plan on the vehicle
    gcs.close()
    gcs = MavPeer(sitl.gcs_port, *GCS)
    gcs.wait_for_vehicle()
    assert [_fields(i) for i in _download(gcs)] == [_fields(i) for i in plan]
    # AUTOPILOT_VERSION tells the truth: the mission protocol's int form, no geofence, no rally points
    got = _ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                     mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0),
               _kind("AUTOPILOT_VERSION"))
    caps = got[-1].capabilities
    assert caps & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert not caps & (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
    current = gcs.recv(3.0, until=_kind("MISSION_CURRENT"))[-1]
    assert (current.seq, current.total, current.mission_state) == (0, 6, mav.MISSION_STATE_NOT_STARTED)
    # the float forms (MISSION_REQUEST -> MISSION_ITEM) serve the same plan
    got = _ask(gcs, mav.MAVLink_mission_request_message(1, 1, 2, PLAN), _kind("MISSION_ITEM"))[-1]
    assert (got.command, got.x, got.param3) == (mav.MAV_CMD_NAV_LOITER_TIME, pytest.approx(lat + 0.05), -2500.0)
    # replaced by a shorter plan; set current; a seq out of range leaves it
    assert _upload(gcs, plan[:2]) == mav.MAV_MISSION_ACCEPTED
    assert len(_download(gcs)) == 2
    got = _ask(gcs, mav.MAVLink_mission_set_current_message(1, 1, 1),
               lambda m: m.get_type() == "MISSION_CURRENT" and m.seq == 1)
    got = _ask(gcs, mav.MAVLink_mission_set_current_message(1, 1, 7), _kind("STATUSTEXT"))
    text = got[-1].text if isinstance(got[-1].text, str) else got[-1].text.decode()
    assert "Mission item 7 does not exist" in text
    assert gcs.recv(2.0, until=_kind("MISSION_CURRENT"))[-1].seq == 1
    got = _ask(gcs, mav.MAVLink_mission_request_int_message(1, 1, 5, PLAN), _kind("MISSION_ACK"))
    assert got[-1].type == mav.MAV_MISSION_INVALID_SEQUENCE
    # cleared
    got = _ask(gcs, mav.MAVLink_mission_clear_all_message(1, 1, PLAN), _kind("MISSION_ACK"))
    assert got[-1].type == mav.MAV_MISSION_ACCEPTED and _download(gcs) == []
    current = gcs.recv(3.0, until=_kind("MISSION_CURRENT"))[-1]
    assert (current.total, current.mission_state) == (65535, mav.MISSION_STATE_NO_MISSION)
    assert sitl.status()["flight_modes"] == ["manual", "stabilised", "auto"]
    gcs.close()


def test_bad_items_partial_lists_and_an_interrupted_upload_leave_the_stored_plan(vehicle):
    sitl, gcs = vehicle
    lat, lon, _, _ = _where(gcs)
    stored = [_item(0, mav.MAV_CMD_NAV_WAYPOINT, lat + 0.05, lon), _item(1, mav.MAV_CMD_NAV_LOITER_UNLIM, lat, lon)]
    assert _upload(gcs, stored) == mav.MAV_MISSION_ACCEPTED
    ok = _item(0, mav.MAV_CMD_NAV_WAYPOINT, lat, lon)
    for bad, result in [
            (_item(1, mav.MAV_CMD_NAV_TAKEOFF, lat, lon), mav.MAV_MISSION_UNSUPPORTED),
            (_item(1, mav.MAV_CMD_NAV_LAND, lat, lon), mav.MAV_MISSION_UNSUPPORTED),
            (_item(1, 31337, lat, lon), mav.MAV_MISSION_UNSUPPORTED),
            (_item(1, mav.MAV_CMD_NAV_WAYPOINT, lat, lon, frame=mav.MAV_FRAME_LOCAL_NED),
             mav.MAV_MISSION_UNSUPPORTED_FRAME),
            (_item(1, mav.MAV_CMD_NAV_WAYPOINT, 91.0, lon), mav.MAV_MISSION_INVALID_PARAM5_X),
            (_item(1, mav.MAV_CMD_NAV_WAYPOINT, lat, 181.0), mav.MAV_MISSION_INVALID_PARAM6_Y),
            (_item(1, mav.MAV_CMD_NAV_WAYPOINT, lat, lon, alt=-9000.0), mav.MAV_MISSION_INVALID_PARAM7),
            (_item(1, mav.MAV_CMD_NAV_LOITER_TURNS, lat, lon, p1=0.0), mav.MAV_MISSION_INVALID_PARAM1),
            (_item(1, mav.MAV_CMD_NAV_LOITER_TIME, lat, lon, p1=60.0, p3=50.0), mav.MAV_MISSION_INVALID_PARAM3),
            (_item(1, mav.MAV_CMD_DO_CHANGE_SPEED, p1=0.0, p2=900.0, frame=mav.MAV_FRAME_MISSION),
             mav.MAV_MISSION_INVALID_PARAM2),
            (_item(1, mav.MAV_CMD_DO_FOLLOW, p1=7.0, frame=mav.MAV_FRAME_MISSION), mav.MAV_MISSION_INVALID_PARAM1)]:
        assert _upload(gcs, [ok, bad]) == result, bad
    # partial lists: a plan goes up and comes down whole
    for partial in (mav.MAVLink_mission_write_partial_list_message(1, 1, 0, 1, PLAN),
                    mav.MAVLink_mission_request_partial_list_message(1, 1, 0, 1, PLAN)):
        assert _ask(gcs, partial, _kind("MISSION_ACK"))[-1].type == mav.MAV_MISSION_UNSUPPORTED
    # geofence and rally points are not stored; too many items do not fit
    got = _ask(gcs, mav.MAVLink_mission_count_message(1, 1, 2, mav.MAV_MISSION_TYPE_FENCE), _kind("MISSION_ACK"))
    assert (got[-1].type, got[-1].mission_type) == (mav.MAV_MISSION_UNSUPPORTED, mav.MAV_MISSION_TYPE_FENCE)
    got = _ask(gcs, mav.MAVLink_mission_count_message(1, 1, 500, PLAN), _kind("MISSION_ACK"))
    assert got[-1].type == mav.MAV_MISSION_NO_SPACE
    # an upload that stops after its first item: asked again, then cancelled
    _ask(gcs, mav.MAVLink_mission_count_message(1, 1, 3, PLAN), _kind("MISSION_REQUEST_INT"))
    got = _ask(gcs, ok, _kind("MISSION_REQUEST_INT"))
    assert got[-1].seq == 1
    got = gcs.recv(RETRY_S * (RETRIES + 2), until=_kind("MISSION_ACK"))
    again = [m for m in got if m.get_type() == "MISSION_REQUEST_INT"]
    assert len(again) == RETRIES and {m.seq for m in again} == {1}
    assert got[-1].get_type() == "MISSION_ACK" and got[-1].type == mav.MAV_MISSION_OPERATION_CANCELLED
    # ... and an item after that is no upload's
    assert _ask(gcs, ok, _kind("MISSION_ACK"))[-1].type == mav.MAV_MISSION_DENIED
    assert [_fields(i) for i in _download(gcs)] == [_fields(i) for i in stored]  # nothing lost
    # the target (sysid 2) stores nothing, and says so as itself
    got = _ask(gcs, mav.MAVLink_mission_count_message(2, 1, 1, PLAN), _kind("MISSION_ACK"))
    assert got[-1].get_srcSystem() == 2 and got[-1].type == mav.MAV_MISSION_DENIED


def test_a_plan_flown_in_auto_reaches_its_waypoint_and_reports_it(vehicle):
    """MAV_CMD_MISSION_START alone switches to AUTO; the failsafe's wings-level flight (no companion) carries
    the vehicle to a waypoint 3 km ahead: MISSION_ITEM_REACHED 0, then the loiter in progress."""
    sitl, gcs = vehicle
    # AUTO with no plan: refused
    got = _ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, *set_mode_params("auto"),
                                                     0, 0, 0, 0, 0), ack_of(mav.MAV_CMD_DO_SET_MODE))
    assert got[-1].result == mav.MAV_RESULT_DENIED
    got = _ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0),
               ack_of(mav.MAV_CMD_MISSION_START))
    assert got[-1].result == mav.MAV_RESULT_DENIED
    lat, lon, heading, alt = _where(gcs)
    ahead = offset_lat_lon_deg(lat, lon, 0.0, 3000.0 * math.cos(heading), 3000.0 * math.sin(heading))
    plan = [_item(0, mav.MAV_CMD_NAV_WAYPOINT, *ahead, alt=alt, p2=300.0),
            _item(1, mav.MAV_CMD_NAV_LOITER_UNLIM, *ahead, alt=alt)]
    assert _upload(gcs, plan) == mav.MAV_MISSION_ACCEPTED
    got = _ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0),
               ack_of(mav.MAV_CMD_MISSION_START))
    assert got[-1].result == mav.MAV_RESULT_ACCEPTED
    got = gcs.recv(3.0, until=lambda m: m.get_type() == "MISSION_CURRENT" and m.mission_state
                   == mav.MISSION_STATE_ACTIVE)
    assert got[-1].mission_mode == 1
    # 3 km at ~120 m/s: ~25 s of sim time, ~6 s of wall time at --speed 4
    got = gcs.recv(20.0, until=_kind("MISSION_ITEM_REACHED"))
    assert got[-1].get_type() == "MISSION_ITEM_REACHED" and got[-1].seq == 0
    current = gcs.recv(3.0, until=_kind("MISSION_CURRENT"))[-1]
    assert (current.seq, current.mission_state) == (1, mav.MISSION_STATE_ACTIVE)
    # clearing the plan in flight is refused; leaving AUTO pauses it, and then it may be cleared
    got = _ask(gcs, mav.MAVLink_mission_clear_all_message(1, 1, PLAN), _kind("MISSION_ACK"))
    assert got[-1].type == mav.MAV_MISSION_DENIED
    got = _ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_MODE, 0,
                                                     *set_mode_params("stabilised"), 0, 0, 0, 0, 0),
               lambda m: m.get_type() == "MISSION_CURRENT" and m.mission_state == mav.MISSION_STATE_PAUSED)
    assert got[-1].mission_mode == 2
    assert _ask(gcs, mav.MAVLink_mission_clear_all_message(1, 1, PLAN), _kind("MISSION_ACK"))[-1].type \
        == mav.MAV_MISSION_ACCEPTED
    # AUTO by SET_MODE, with a plan again: the HEARTBEAT says AUTO (ArduPlane's 10) once a companion flies
    assert _upload(gcs, [_item(0, mav.MAV_CMD_NAV_LOITER_UNLIM, *ahead, alt=alt)]) == mav.MAV_MISSION_ACCEPTED
    got = _ask(gcs, mav.MAVLink_set_mode_message(1, *set_mode_params("auto")),
               ack_of(mav.MAVLINK_MSG_ID_SET_MODE))
    assert got[-1].result == mav.MAV_RESULT_ACCEPTED
    assert sitl.status()["flight_mode"] == "auto"
    with MavPeer(sitl.companion_port) as companion:
        companion.wait_for_vehicle()
        beats = []
        for _ in range(40):
            companion.manual_control()
            beats += [m for m in companion.recv(0.03) if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
        assert beats and beats[-1].custom_mode == CustomMode.AUTO
        assert beats[-1].base_mode & mav.MAV_MODE_FLAG_AUTO_ENABLED


def test_pymavlinks_own_waypoint_loader_uploads_the_shipped_plan_as_float_items(vehicle):
    """pymavlink's mavwp.MAVWPLoader (what MAVProxy's wp module is built on) reads the QGC WPL 110 file and
    its MISSION_ITEMs (the float form) go up as a ground station sends them; the download gives them back."""
    from pymavlink import mavwp

    from modpilot.modules import MODULES_DIR

    sitl, gcs = vehicle
    loader = mavwp.MAVWPLoader(target_system=1, target_component=1)
    assert loader.load(str(MODULES_DIR / "plans" / "demo.waypoints")) == 4
    items = [loader.wp(i) for i in range(loader.count())]
    assert _upload(gcs, items) == mav.MAV_MISSION_ACCEPTED
    down = _download(gcs)
    assert [(i.command, i.frame) for i in down] == [(w.command, w.frame) for w in items]
    # the float form carries float32 degrees: within 1e-6 deg (0.1 m) of the file's
    assert all(abs(i.x - w.x * 1e7) <= 10 and abs(i.y - w.y * 1e7) <= 10 for i, w in zip(down, items))
