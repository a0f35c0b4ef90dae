"""A ground station's first conversation with the SITL, over real UDP on loopback from another process.

What QGroundControl asks when a vehicle appears (its InitialConnectStateMachine: AUTOPILOT_VERSION,
PROTOCOL_VERSION, component information, standard modes, the parameters, the mission, fence
and rally points) and what MAVSDK asks (AUTOPILOT_VERSION, message intervals, home), each
answered as docs/ground-station.md tables it. Plus: the SITL's identity parameters, its
--run-id, and a clear exit when its ports are taken.
"""
import subprocess
import sys
import time

import pytest

from modpilot.mavlink_defs import modpilot as mav
from modpilot.mavlink_defs.identity import AIRCRAFT_PARAM, RUN_ID_PARAM, aircraft_code, sitl_lock_port
from modpilot.sitl.services.protocol_version import CRC_EXTRA, MSG_ID as PROTOCOL_VERSION_ID, decode_payload

from tests.mavtools import MavPeer, SitlProcess, fresh_instance

pytestmark = pytest.mark.slow

# Messages QGroundControl requests that neither our dialect nor pymavlink's common.xml defines
# (development.xml): the SITL has none of them and must say so.
COMPONENT_INFORMATION_ID, COMPONENT_METADATA_ID, AVAILABLE_MODES_ID = 395, 397, 435
STREAMS = {"ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "GPS_RAW_INT", "VFR_HUD", "SYS_STATUS",
           "SYSTEM_TIME", "HEARTBEAT", "ADSB_VEHICLE", "STATUSTEXT"}


def ask(gcs: MavPeer, msg, until, seconds: float = 3.0) -> list:
    """Send ``msg``; the non-stream messages received until ``until(m)`` holds (which must happen)."""
    gcs.send(msg)
    got = [m for m in gcs.recv(seconds, until=until) if m.get_type() not in STREAMS]
    assert got and until(got[-1]), f"no answer to {msg.get_type()}: got {[m.get_type() for m in got]}"
    return got


def ack_of(command):
    return lambda m: m.get_type() == "COMMAND_ACK" and m.command == command


def request_message(msg_id, target=1):
    return mav.MAVLink_command_long_message(target, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, msg_id, 0, 0, 0, 0, 0, 0)


def protocol_version_of(messages):
    """The fields of the one PROTOCOL_VERSION among ``messages`` (our dialect decodes it as UNKNOWN_300)."""
    frames = [bytes(m.get_msgbuf()) for m in messages if m.get_type() == f"UNKNOWN_{PROTOCOL_VERSION_ID}"]
    assert len(frames) == 1
    frame = frames[0]
    n = frame[1]
    crc = mav.x25crc(frame[1:10 + n])
    crc.accumulate(bytes([CRC_EXTRA]))
    assert frame[0] == mav.PROTOCOL_MARKER_V2 and int.from_bytes(frame[10 + n:12 + n], "little") == crc.crc
    assert frame[5:7] == bytes([1, 1])  # sysid 1 compid 1
    return decode_payload(frame[10:10 + n])


def test_qgroundcontrol_connect_sequence_is_answered(tmp_path):
    with SitlProcess(tmp_path, "--aircraft", "uav_type2", "--scenario", "track", "--run-id", "4242") as sitl, \
            MavPeer(sitl.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()
        gcs.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        gcs.send(mav.MAVLink_system_time_message(int(time.time() * 1e6), 0))  # QGC sends its clock
        # 1. AUTOPILOT_VERSION (REQUEST_MESSAGE; MAVSDK falls back to the deprecated command)
        got = ask(gcs, request_message(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION), ack_of(mav.MAV_CMD_REQUEST_MESSAGE))
        version = next(m for m in got if m.get_type() == "AUTOPILOT_VERSION")
        assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 and got[-1].result == mav.MAV_RESULT_ACCEPTED
        assert (got[-1].target_system, got[-1].target_component) == (255, 190)
        got = ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0,
                                                        0, 0, 0, 0), ack_of(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES))
        assert any(m.get_type() == "AUTOPILOT_VERSION" for m in got) and got[-1].result == mav.MAV_RESULT_ACCEPTED
        # 2. PROTOCOL_VERSION, both ways of asking
        got = ask(gcs, request_message(PROTOCOL_VERSION_ID), ack_of(mav.MAV_CMD_REQUEST_MESSAGE))
        assert protocol_version_of(got)["max_version"] == 200 and got[-1].result == mav.MAV_RESULT_ACCEPTED
        got = ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, 0, 1, 0, 0, 0, 0,
                                                        0, 0), ack_of(mav.MAV_CMD_REQUEST_PROTOCOL_VERSION))
        assert protocol_version_of(got)["version"] == 200 and got[-1].result == mav.MAV_RESULT_ACCEPTED
        # 3. component information and standard modes: none here, said at once (no retries)
        for msg_id in (COMPONENT_METADATA_ID, COMPONENT_INFORMATION_ID, AVAILABLE_MODES_ID):
            got = ask(gcs, request_message(msg_id), ack_of(mav.MAV_CMD_REQUEST_MESSAGE))
            assert [m.get_type() for m in got] == ["COMMAND_ACK"] and got[-1].result == mav.MAV_RESULT_UNSUPPORTED
        # 4. the parameters, with what the vehicle says about itself
        gcs.send(mav.MAVLink_param_request_list_message(1, 0))
        values = [m for m in gcs.recv(3.0, until=lambda m: m.get_type() == "PARAM_VALUE"
                                      and m.param_index == m.param_count - 1) if m.get_type() == "PARAM_VALUE"]
        assert sorted(v.param_index for v in values) == list(range(values[0].param_count))
        by_name = {v.param_id: v.param_value for v in values}
        assert by_name[AIRCRAFT_PARAM] == aircraft_code("uav_type2") == 2.0 and by_name[RUN_ID_PARAM] == 4242.0
        for name, value in ((RUN_ID_PARAM, 7.0), (AIRCRAFT_PARAM, 1.0)):  # read-only: the unchanged value
            got = ask(gcs, mav.MAVLink_param_set_message(1, 1, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32),
                      lambda m: m.get_type() == "PARAM_VALUE")
            assert got[-1].param_id == name and got[-1].param_value == by_name[name]
        # 5. the mission, the geofence and the rally points: an empty store of each
        for mission_type in (mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE, mav.MAV_MISSION_TYPE_RALLY):
            got = ask(gcs, mav.MAVLink_mission_request_list_message(1, 1, mission_type),
                      lambda m: m.get_type() == "MISSION_COUNT")
            count = got[-1]
            assert (count.count, count.mission_type, count.target_system, count.target_component) == \
                (0, mission_type, 255, 190)
            gcs.send(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_ACCEPTED, mission_type))  # QGC closes it
        # HOME_POSITION on request (MAVSDK, and QGC's map)
        got = ask(gcs, request_message(mav.MAVLINK_MSG_ID_HOME_POSITION), ack_of(mav.MAV_CMD_REQUEST_MESSAGE))
        assert any(m.get_type() == "HOME_POSITION" for m in got) and got[-1].result == mav.MAV_RESULT_ACCEPTED
        got = ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0),
                  ack_of(mav.MAV_CMD_GET_HOME_POSITION))
        assert any(m.get_type() == "HOME_POSITION" for m in got)
        status = sitl.status()
    g = status["links"]["gcs"]
    assert g["system_time_in"] == 1 and g["heartbeats_in"] == 1 and g.get("unknown_param", 0) == 0
    assert g.get("ignored", 0) == 0  # every message of the sequence had its handler
    assert sitl.stop() == 0


def test_an_empty_store_is_answered_and_the_target_answers_for_itself(tmp_path):
    # the plan's own protocol (uploads, downloads, AUTO): tests/sitl/test_mission_protocol.py
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl, MavPeer(sitl.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()
        is_ack = lambda m: m.get_type() == "MISSION_ACK"  # noqa: E731
        got = ask(gcs, mav.MAVLink_mission_count_message(1, 1, 0, mav.MAV_MISSION_TYPE_MISSION), is_ack)
        assert got[-1].type == mav.MAV_MISSION_ACCEPTED  # an empty plan: the store cleared
        got = ask(gcs, mav.MAVLink_mission_clear_all_message(1, 1, mav.MAV_MISSION_TYPE_ALL), is_ack)
        assert (got[-1].type, got[-1].mission_type) == (mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_ALL)
        got = ask(gcs, mav.MAVLink_mission_set_current_message(1, 1, 2), lambda m: m.get_type() == "MISSION_CURRENT")
        assert (got[-1].seq, got[-1].total, got[-1].mission_state) == (0, 65535, mav.MISSION_STATE_NO_MISSION)
        got = ask(gcs, mav.MAVLink_mission_request_int_message(1, 1, 0, mav.MAV_MISSION_TYPE_MISSION), is_ack)
        assert got[-1].type == mav.MAV_MISSION_INVALID_SEQUENCE
        # message intervals, read back
        got = ask(gcs, mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                                        mav.MAVLINK_MSG_ID_ATTITUDE, 0, 0, 0, 0, 0, 0),
                  ack_of(mav.MAV_CMD_GET_MESSAGE_INTERVAL))
        interval = next(m for m in got if m.get_type() == "MESSAGE_INTERVAL")
        assert (interval.message_id, interval.interval_us) == (mav.MAVLINK_MSG_ID_ATTITUDE, 50_000)
        # the target (sysid 2): its own messages and an empty mission store, answered as sysid 2
        got = ask(gcs, request_message(mav.MAVLINK_MSG_ID_ATTITUDE, target=2), ack_of(mav.MAV_CMD_REQUEST_MESSAGE))
        assert got[-1].get_srcSystem() == 2 and got[-1].result == mav.MAV_RESULT_ACCEPTED
        got = ask(gcs, mav.MAVLink_mission_request_list_message(2, 1, mav.MAV_MISSION_TYPE_MISSION),
                  lambda m: m.get_type() == "MISSION_COUNT")
        assert got[-1].get_srcSystem() == 2 and got[-1].count == 0
        # a command for the companion's component is not the autopilot's to answer
        gcs.send(mav.MAVLink_command_long_message(1, 191, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                  mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
        late = gcs.recv(1.0)
        assert not [m for m in late if m.get_type() in ("COMMAND_ACK", "AUTOPILOT_VERSION")]
        status = sitl.status()
    assert status["links"]["gcs"]["other_component"] == 1


def run_sitl(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "modpilot", "sitl", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("run_id", ["0", "16777216", "-3"])
def test_a_bad_run_id_is_a_plain_error(run_id):
    out = run_sitl("--run-id", run_id, "--instance", str(fresh_instance()), "--max-sim-s", "0.1")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"run id {run_id}" in out.stderr and "1..16777215" in out.stderr


def test_a_held_port_gives_one_line_naming_its_holder_and_exit_2():
    instance = fresh_instance()
    port = sitl_lock_port(instance)
    holder = subprocess.Popen([sys.executable, "-c", "import socket, sys; s = socket.socket(socket.AF_INET, "
                               f"socket.SOCK_DGRAM); s.bind(('127.0.0.1', {port})); print('bound', flush=True); "
                               "sys.stdin.read()"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "bound"
        started = time.monotonic()
        out = run_sitl("--instance", str(instance), "--max-sim-s", "0.1", timeout=30)
        elapsed_s = time.monotonic() - started
    finally:
        holder.stdin.close()
        holder.wait(10)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and "Traceback" not in out.stderr and len(lines) == 1
    assert f"udp 127.0.0.1:{port} is in use by pid {holder.pid}" in lines[0]
    assert f"SITL instance {instance} holds this port" in lines[0]
    assert elapsed_s < 15  # before JSBSim loads


def test_a_stray_sitl_of_the_same_instance_is_named(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track") as stray, MavPeer(stray.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()  # the stray is up and bound
        out = run_sitl("--instance", str(stray.instance), "--max-sim-s", "0.1", timeout=30)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"is in use by pid {stray.proc.pid}" in out.stderr and "modpilot sitl" in out.stderr


def test_a_restarted_sitl_sends_from_a_new_address(tmp_path):
    """Listeners (the monitor) tell a restarted vehicle by its new source port; the lock port is
    released when the SITL stops, so the same instance starts again at once."""
    seen = []
    instance = fresh_instance()
    for _ in range(2):
        with SitlProcess(tmp_path, "--scenario", "track", instance=instance) as sitl, \
                MavPeer(sitl.gcs_port, 255, 190) as gcs:
            gcs.wait_for_vehicle()
            seen.append(gcs.vehicle)
        assert sitl.proc.returncode == 0
    assert seen[0] != seen[1]
