"""What MAVProxy shows of the SITL, over real UDP on loopback: true mode names, no fence breach, MAVFTP
refused at once.

Read with pymavlink's own maps and MAVProxy's own rules (its mode names are pymavlink's
``mode_string_v10``; its fence module says "fence breach" when SYS_STATUS's MAV_SYS_STATUS_GEOFENCE
health bit is clear; its param module fetches ``@PARAM/param.pck`` over MAVFTP first). Where
MAVProxy itself is installed (``pip install --no-deps MAVProxy defusedxml pynmeagps pyserial``), the
last test runs it against the SITL and reads what it prints.
"""
import os
import re
import shutil
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil

from modpilot.mavlink_defs import modpilot as mav
from modpilot.mavlink_defs.modes import CustomMode
from modpilot.sitl.services.ftp import HEADER, PAYLOAD_LEN, parse_header
from tests.mavtools import MavPeer, SitlProcess

pytestmark = pytest.mark.slow

MAVPROXY = (255, 230)  # MAVProxy's source system and component (its defaults)
PARAM_FILE = b"@PARAM/param.pck?withdefaults=1"  # what MAVProxy's param module asks for first
RECEIVED = re.compile(r"Received (\d+) parameters")  # after its prompt ("STABILIZE> ")


def _from(sysid, kind):
    return lambda m: m.get_type() == kind and m.get_srcSystem() == sysid


def _fence_healthy(sys_status) -> bool:
    """MAVProxy's fence module (mavproxy_fence.py handle_sys_status): healthy unless the bit is clear."""
    bit = mavutil.mavlink.MAV_SYS_STATUS_GEOFENCE
    return (sys_status.onboard_control_sensors_health & bit) == bit


def _ftp_request(seq: int, session: int, opcode: int, data: bytes = b"") -> list[int]:
    return list((HEADER.pack(seq, session, opcode, len(data), 0, 0, 0, 0) + data).ljust(PAYLOAD_LEN, b"\0"))


def test_modes_fence_and_ftp_as_mavproxy_reads_them(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl, \
            MavPeer(sitl.gcs_port, *MAVPROXY) as gcs, MavPeer(sitl.companion_port) as companion:
        gcs.wait_for_vehicle()
        companion.wait_for_vehicle()
        # no companion commands yet: the failsafe flies it, shown as ArduPlane's STABILIZE (wings level)
        got = gcs.recv(5.0, until=lambda m: _from(1, "HEARTBEAT")(m) and m.custom_mode == CustomMode.FAILSAFE)
        beats = [m for m in got if _from(1, "HEARTBEAT")(m)]
        assert beats and mavutil.mode_string_v10(beats[-1]) == "STABILIZE"
        statuses = [m for m in got + gcs.recv(1.5) if _from(1, "SYS_STATUS")(m)]
        target = gcs.recv(3.0, until=_from(2, "HEARTBEAT"))[-1]
        assert mavutil.mode_string_v10(target) == "AUTO"  # the target flies its script
        # the companion flies: MANUAL; sticks in the stabilised mode would show FBWA (tests/sitl/test_vehicle_modes.py)
        flying = []
        for _ in range(60):  # 1.5 s of wall time, 3 s of sim time, MANUAL_CONTROL at 40 Hz
            companion.manual_control()
            companion.recv(0.001)
            flying += [m for m in gcs.recv(0.025) if _from(1, "HEARTBEAT")(m) or _from(1, "SYS_STATUS")(m)]
        beats = [m for m in flying if m.get_type() == "HEARTBEAT"]
        assert beats and beats[-1].custom_mode == CustomMode.MANUAL and mavutil.mode_string_v10(beats[-1]) == "MANUAL"
        # no geofence, none breached, in the failsafe and out of it: MAVProxy says nothing of a fence
        statuses += [m for m in flying if m.get_type() == "SYS_STATUS"]
        assert len(statuses) >= 2 and all(_fence_healthy(s) for s in statuses)
        assert not statuses[-1].onboard_control_sensors_present & mav.MAV_SYS_STATUS_GEOFENCE
        # MAVFTP: not advertised, and a request is refused at once (MAVProxy then fetches the parameters)
        gcs.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                  mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
        version = gcs.recv(3.0, until=lambda m: m.get_type() == "AUTOPILOT_VERSION")[-1]
        assert version.get_type() == "AUTOPILOT_VERSION"
        assert not version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_FTP
        gcs.send(mav.MAVLink_file_transfer_protocol_message(0, 1, 1, _ftp_request(
            41, 82, mav.MAV_FTP_OPCODE_OPENFILERO, PARAM_FILE)))
        sent = time.monotonic()
        got = gcs.recv(2.0, until=lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL")
        answered_s = time.monotonic() - sent
        nak = got[-1]
        assert nak.get_type() == "FILE_TRANSFER_PROTOCOL" and answered_s < 1.0
        assert (nak.get_srcSystem(), nak.get_srcComponent()) == (1, 1)
        assert (nak.target_system, nak.target_component) == MAVPROXY
        reply = parse_header(nak.payload)
        assert reply == {"seq_number": 42, "session": 82, "opcode": mav.MAV_FTP_OPCODE_NAK, "size": 1,
                         "req_opcode": mav.MAV_FTP_OPCODE_OPENFILERO, "burst_complete": 0, "offset": 0,
                         "data": bytes([mav.MAV_FTP_ERR_UNKNOWNCOMMAND])}
        # any other request too (a directory listing); a reply that reaches the vehicle gets nothing
        gcs.send(mav.MAVLink_file_transfer_protocol_message(0, 1, 1, _ftp_request(
            0xFFFF, 3, mav.MAV_FTP_OPCODE_LISTDIRECTORY, b"/")))
        got = gcs.recv(2.0, until=lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL")
        reply = parse_header(got[-1].payload)
        assert (reply["seq_number"], reply["session"], reply["req_opcode"]) == (0, 3, mav.MAV_FTP_OPCODE_LISTDIRECTORY)
        gcs.send(mav.MAVLink_file_transfer_protocol_message(0, 1, 1, _ftp_request(7, 3, mav.MAV_FTP_OPCODE_NAK)))
        assert not [m for m in gcs.recv(1.0) if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
        status = sitl.status()
    assert status["links"]["gcs"].get("ignored", 0) == 0


def _mavproxy_command() -> list[str] | None:
    try:
        import MAVProxy  # noqa: F401
    except ImportError:
        script = shutil.which("mavproxy.py")
        return [script] if script else None
    return [sys.executable, "-m", "MAVProxy.mavproxy"]


def _start_mavproxy(command: list[str], port: int, folder, typed: bool):
    """MAVProxy on the SITL's ground-station port, its output read line by line as it comes: (process, lines,
    reader thread). ``typed``: its prompt reads commands from our pipe; else non-interactive, no input."""
    proxy = subprocess.Popen([*command, "--master", f"udp:127.0.0.1:{port}", "--state-basedir", str(folder),
                              *([] if typed else ["--non-interactive"])],
                             stdin=subprocess.PIPE if typed else subprocess.DEVNULL, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, cwd=folder, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(line.rstrip() for line in proxy.stdout), daemon=True)
    reader.start()
    return proxy, lines, reader


def test_mavproxy_itself_shows_the_failsafe_without_a_fence_breach_or_an_ftp_timeout(tmp_path):
    command = _mavproxy_command()
    if command is None:
        pytest.skip("MAVProxy is not installed (pip install --no-deps MAVProxy defusedxml pynmeagps pyserial)")
    with SitlProcess(tmp_path, "--scenario", "track") as sitl:
        proxy, lines, reader = _start_mavproxy(command, sitl.gcs_port, tmp_path, typed=False)
        try:  # the parameters come once MAVFTP was refused; then a few more SYS_STATUS, where a breach would show
            deadline = time.monotonic() + 40
            while not any(RECEIVED.search(line) for line in lines) and time.monotonic() < deadline:
                time.sleep(0.2)
            time.sleep(3.0)
        finally:
            proxy.kill()  # its own shutdown unloads every module slowly: nothing to see there
            proxy.wait(10)
            reader.join(5)
    shown = "\n".join(lines)
    assert "Mode STABILIZE" in shown, shown  # the failsafe flies it (no companion): wings level
    assert "fence breach" not in shown and "FTP: request timed out" not in shown, shown
    received = [int(m.group(1)) for m in map(RECEIVED.search, lines) if m]
    assert received and received[0] >= 7, shown  # every parameter, fetched the plain way


def test_mavproxy_loads_lists_and_starts_a_plan(tmp_path):
    """MAVProxy's own `wp load` (a QGC WPL 110 file), `wp list`, `mode AUTO` and `wp set`, typed at its prompt."""
    command = _mavproxy_command()
    if command is None:
        pytest.skip("MAVProxy is not installed (pip install --no-deps MAVProxy defusedxml pynmeagps pyserial)")
    from modpilot.modules import MODULES_DIR

    with SitlProcess(tmp_path, "--scenario", "approach+track") as sitl:
        proxy, lines, reader = _start_mavproxy(command, sitl.gcs_port, tmp_path, typed=True)

        def typed(text: str, until: str, seconds: float = 20.0) -> None:
            proxy.stdin.write(text + "\n")
            proxy.stdin.flush()
            deadline = time.monotonic() + seconds
            while not any(until in line for line in lines) and time.monotonic() < deadline:
                time.sleep(0.1)

        try:
            deadline = time.monotonic() + 40
            while not any(RECEIVED.search(line) for line in lines) and time.monotonic() < deadline:
                time.sleep(0.2)
            typed(f"wp load {MODULES_DIR / 'plans' / 'demo.waypoints'}", "MISSION_ACK")
            typed("wp list", "Saved 4 waypoints")
            typed("mode AUTO", "DO_SET_MODE")
            typed("wp set 1", "DO_SET_MISSION_CURRENT")
        finally:
            proxy.kill()
            proxy.wait(10)
            reader.join(5)
    shown = "\n".join(lines)
    assert "Sent all 4 waypoints" in shown and "Got MISSION_ACK: TYPE_MISSION: ACCEPTED" in shown, shown
    listed = [line for line in lines if line.startswith(("16 ", "32 ", "20 "))]
    assert [line.split()[0] for line in listed] == ["16", "16", "32", "20"], shown  # the plan, downloaded back
    assert "AP: Mode auto" in shown and "DO_SET_MODE: ACCEPTED" in shown, shown
    assert "DO_SET_MISSION_CURRENT: ACCEPTED" in shown, shown
