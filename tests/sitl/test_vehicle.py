"""The SITL vehicle as a separate process, over real UDP on loopback, with pymavlink."""
import math
import os
import random
import subprocess
import sys
import time
from pathlib import Path
from collections import Counter

import pytest
from pymavlink import mavutil
from modpilot.mavlink_defs import modpilot as mav

from tests.mavtools import MavPeer, SitlProcess

pytestmark = pytest.mark.slow


def by_sim_time(messages, kind, sysid, t0_ms, t1_ms):
    return [m for m in messages if m.get_type() == kind and m.get_srcSystem() == sysid
            and t0_ms <= m.time_boot_ms < t1_ms]


def test_vehicle_target_and_every_stream_at_its_rate(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "4") as sitl, MavPeer(sitl.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()
        msgs = gcs.recv(2.5)  # 10 s of sim time at 4x
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
    assert hb and hb[-1].type == mav.MAV_TYPE_FIXED_WING and hb[-1].autopilot == mav.MAV_AUTOPILOT_GENERIC
    # rates in sim time over [2 s, 7 s): 5 s of each stream
    for kind, sysid, hz in [("ATTITUDE", 1, 20), ("GLOBAL_POSITION_INT", 1, 10), ("LOCAL_POSITION_NED", 1, 10),
                            ("VFR_HUD", 1, 5), ("GPS_RAW_INT", 1, 5), ("SYSTEM_TIME", 1, 1),
                            ("GLOBAL_POSITION_INT", 2, 10), ("ATTITUDE", 2, 10)]:
        if kind in ("VFR_HUD",):
            continue  # VFR_HUD carries no time stamp: counted below
        key = "time_usec" if kind == "GPS_RAW_INT" else "time_boot_ms"
        scale = 1000 if kind == "GPS_RAW_INT" else 1
        n = sum(1 for m in msgs if m.get_type() == kind and m.get_srcSystem() == sysid
                and 2000 <= getattr(m, key) / scale < 7000)
        assert abs(n - 5 * hz) <= 1, (kind, sysid, n)
    counts = Counter((m.get_srcSystem(), m.get_type()) for m in msgs)
    assert counts[(1, "VFR_HUD")] >= 40 and counts[(1, "SYS_STATUS")] >= 8 and counts[(2, "HEARTBEAT")] >= 8
    # never 0/0, and the target is also ADSB traffic on the own-ship's stream
    own = [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == 1]
    assert all(abs(m.lat) > 1e6 and abs(m.lon) > 1e6 for m in own)
    i = max(k for k, m in enumerate(msgs[:-20]) if m.get_type() == "ADSB_VEHICLE")
    adsb = msgs[i]
    assert adsb.get_srcSystem() == 1 and adsb.callsign == "TARGET"
    # the target's own report sent in the same tick (ADSB at 2 Hz, the target's at 10 Hz)
    same_tick = next(m for m in msgs[i:] if m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == 2)
    assert adsb.lat == same_tick.lat and adsb.lon == same_tick.lon
    home = [m for m in msgs if m.get_type() == "HOME_POSITION"]
    assert home and home[0].latitude == 45_000_000


def test_roll_command_rolls_right_then_failsafe_engages_and_releases(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl, MavPeer(sitl.companion_port) as comp:
        comp.wait_for_vehicle()
        rolls, texts, states = [], [], []
        for _ in range(40):  # 40 x 25 ms wall = 2 s of sim time of right stick
            comp.manual_control(x=0, y=600, z=700, r=0)
            for m in comp.recv(0.025):
                if m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1:
                    rolls.append(math.degrees(m.roll))
        assert max(rolls) > 5.0  # stick right -> right wing down
        # silence: failsafe after 0.5 s of sim time, wings levelled again
        msgs = comp.recv(3.0)
        texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
        states = [m.system_status for m in msgs if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
        assert any("Failsafe" in t for t in texts) and states[-1] == mav.MAV_STATE_CRITICAL
        level = [abs(math.degrees(m.roll)) for m in msgs if m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1]
        assert level[-1] < level[0] or level[-1] < 3.0
        for _ in range(20):
            comp.manual_control(x=0, y=0, z=700, r=0)
            msgs = comp.recv(0.05)
            texts += [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
            states += [m.system_status for m in msgs if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
        assert any("cleared" in t for t in texts) and states[-1] == mav.MAV_STATE_ACTIVE
        assert sitl.status()["manual_control"] >= 40  # the status file is rewritten once a second


def _lockstep_flight(tmp_path, tag):
    telemetry = []
    folder = tmp_path / tag
    folder.mkdir()
    with SitlProcess(folder, "--scenario", "track", "--lockstep", "--seed", "5", "--noise", "20") as sitl, \
            MavPeer(sitl.companion_port) as comp:
        comp.wait_for_vehicle()
        comp.recv(0.3)
        for k in range(25):
            comp.manual_control(x=-100 if k % 5 else 0, y=300 * (-1) ** (k // 8), z=650, r=0)
            got = comp.recv(2.0, until=lambda m: m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1
                            and m.time_boot_ms >= 200 * (k + 1))
            telemetry += [m for m in got if m.get_type() in ("ATTITUDE", "GLOBAL_POSITION_INT")
                          and m.time_boot_ms > 0]
        telemetry += [m for m in comp.recv(0.3) if m.get_type() in ("ATTITUDE", "GLOBAL_POSITION_INT")
                      and m.time_boot_ms > 0]
        status = sitl.final_status()
    return [(m.get_type(), m.get_srcSystem(), tuple(m.to_dict().values())) for m in telemetry], status


def test_lockstep_is_deterministic(tmp_path):
    first, status = _lockstep_flight(tmp_path, "a")
    second, _ = _lockstep_flight(tmp_path, "b")
    assert status["sim_time_s"] == pytest.approx(25 * 0.2)
    # lockstep sends one message per stream per 0.2 s period: own + target, ATTITUDE + position
    assert len(first) == 25 * 4 and first == second


def test_signing_rejects_unsigned_wrong_key_and_replayed_control(tmp_path):
    key = os.urandom(32)
    keyfile = tmp_path / "key.bin"
    keyfile.write_bytes(key)
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2", "--signing-key", str(keyfile)) as sitl:
        with MavPeer(sitl.companion_port) as plain:
            plain.wait_for_vehicle()  # HEARTBEATs may stay unsigned... ours are signed, still decodable
            for _ in range(5):
                plain.manual_control(y=500)
            plain.recv(0.2)
        with MavPeer(sitl.companion_port, key=os.urandom(32)) as wrong:
            wrong.wait_for_vehicle()
            for _ in range(4):
                wrong.manual_control(y=500)
            wrong.recv(0.2)
        with MavPeer(sitl.companion_port, key=key) as good:
            good.wait_for_vehicle()
            frame = good.manual_control(y=500)
            for _ in range(3):
                good.send_raw(frame)  # replays of one signed frame
            good.recv(1.2)
            status = sitl.status()
    c = status["links"]["companion"]
    assert c.get("unsigned") == 5 and c.get("bad_signature") == 4 and c.get("replayed") == 3
    assert status["manual_control"] == 1


def test_fuzz_leaves_streams_running_and_counts_what_it_dropped(tmp_path):
    rng = random.Random(1)
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl, MavPeer(sitl.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()
        valid = bytes(mav.MAVLink_param_request_list_message(1, 1).pack(gcs.encoder))
        sent = Counter()
        for i in range(3000):
            if i % 25 == 0:
                time.sleep(0.002)  # ~12k frames/s: fast, but within what the kernel buffers for the SITL
            kind = i % 5
            if kind == 0:
                gcs.send_raw(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300))))
            elif kind == 1:
                frame = bytearray(valid)
                frame[rng.randrange(10, len(frame))] ^= 0xFF  # a bad CRC or bad payload
                gcs.send_raw(bytes(frame))
                sent["mutated"] += 1
            elif kind == 2:
                gcs.send_raw(valid[: rng.randint(1, len(valid) - 1)])  # truncated
            elif kind == 3:
                gcs.send(mav.MAVLink_param_request_list_message(7, 1))  # another vehicle's
                sent["other"] += 1
            else:
                gcs.send_raw(b"\xfd\x01\x00\x00\x00\xff\xbe\x39\x30\x00" + b"\x00\x00\x00")  # unknown msg id
        during = gcs.recv(2.0)
        status = sitl.status()
    assert sitl.proc.returncode == 0
    att = [m for m in during if m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1]
    assert len(att) >= 60  # 2 s wall at 2x = 4 s of sim at 20 Hz, with margin
    g = status["links"]["gcs"]
    assert g["other_sysid"] == sent["other"]
    assert g.get("bad_crc", 0) + g.get("bad_data", 0) + g.get("unknown_msgid", 0) >= sent["mutated"]


def test_params_commands_timesync_and_a_tlog_that_reads_back(tmp_path):
    tlog = tmp_path / "flight.tlog"
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2", "--tlog", str(tlog)) as sitl, \
            MavPeer(sitl.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()
        gcs.send(mav.MAVLink_param_request_list_message(1, 1))
        params = [m for m in gcs.recv(1.0) if m.get_type() == "PARAM_VALUE"]
        assert {p.param_id for p in params} >= {"FS_TIMEOUT", "MC_SYSID", "MC_COMPID"}
        gcs.send(mav.MAVLink_param_set_message(1, 1, b"FS_TIMEOUT", 2.0, mav.MAV_PARAM_TYPE_REAL32))
        answer = gcs.recv(1.0, until=lambda m: m.get_type() == "PARAM_VALUE")
        assert answer[-1].param_id == "FS_TIMEOUT" and answer[-1].param_value == 2.0
        gcs.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                  mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
        got = gcs.recv(1.0, until=lambda m: m.get_type() == "COMMAND_ACK")
        assert any(m.get_type() == "AUTOPILOT_VERSION" for m in got)
        assert got[-1].result == mav.MAV_RESULT_ACCEPTED
        gcs.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                  mav.MAVLINK_MSG_ID_ATTITUDE, 500_000, 0, 0, 0, 0, 0))
        gcs.recv(0.3)
        slow = [m for m in gcs.recv(2.0) if m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1]
        assert 6 <= len(slow) <= 10  # 2 Hz over 4 s of sim
        gcs.send(mav.MAVLink_timesync_message(0, 123456))
        sync = gcs.recv(1.0, until=lambda m: m.get_type() == "TIMESYNC")
        assert sync[-1].ts1 == 123456 and sync[-1].tc1 > 0
    assert sitl.proc.returncode == 0  # SIGTERM: a clean stop
    log = mavutil.mavlink_connection(str(tlog))
    kinds, stamps = Counter(), []
    while (m := log.recv_match()) is not None:
        kinds[m.get_type()] += 1
        stamps.append(m._timestamp)
    assert kinds["ATTITUDE"] > 20 and kinds["PARAM_REQUEST_LIST"] == 1 and kinds["PARAM_VALUE"] >= 5
    assert stamps == sorted(stamps)


def test_only_the_configured_sender_controls_and_out_of_range_axes_are_counted(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl:
        with MavPeer(sitl.companion_port, sysid=1, compid=42) as stranger:  # not compid 191
            stranger.wait_for_vehicle()
            for _ in range(3):
                stranger.manual_control(y=900)
            stranger.recv(0.2)
        with MavPeer(sitl.companion_port) as comp:
            comp.wait_for_vehicle()
            comp.manual_control(x=2000, y=-5000, z=1200, r=0)  # three axes out of range
            comp.manual_control(x=0, y=0, z=600, r=0, target=3)  # for another vehicle
            comp.send(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 2, 1))
            comp.recv(1.3)
            slow = [m for m in comp.recv(2.0) if m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1]
            status = sitl.status()
    c = status["links"]["companion"]
    assert c["unauthorized_control"] == 3 and c["clamped_axes"] == 3 and c["other_sysid"] == 1
    assert status["manual_control"] == 1
    assert 6 <= len(slow) <= 10  # REQUEST_DATA_STREAM EXTRA1 (ATTITUDE) at 2 Hz: 4 s of sim


def test_tlog_reads_with_mavlogdump(tmp_path):
    tlog = tmp_path / "f.tlog"
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "4", "--tlog", str(tlog),
                     "--max-sim-s", "5") as sitl:
        sitl.proc.wait(30)
    dump = Path(sys.executable).with_name("mavlogdump.py")
    out = subprocess.run([sys.executable, str(dump), "--types", "ATTITUDE", str(tlog)], capture_output=True,
                         text=True, timeout=60)
    lines = [line for line in out.stdout.splitlines() if "ATTITUDE" in line]
    # nobody listened to either stream: the record still holds every stream at its rate
    assert out.returncode == 0 and 150 <= len(lines) <= 153  # 5 s x (20 own + 10 target) + t = 0
