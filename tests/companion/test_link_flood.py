"""A lockstep flight of the real SITL and companion succeeds while another process floods the
companion's udp port with junk and spoofed frames (issue 16: 30,000 such datagrams used to
end the flight in ``link_lost`` and a deadlock)."""
import json
import random
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.mavtools import SitlProcess

pytestmark = pytest.mark.slow

REPO_DIR = Path(__file__).resolve().parents[2]
FLOOD_DATAGRAMS = 20_000
FLOOD_LIMIT_S = 60.0  # the flood stops by itself after this long, started or not
FLOOD_RATE_HZ = 10_000.0  # a lockstep flight of the short scenario lasts a few seconds: meet it
SPOOFED_LAT_DEG = -33.0  # where the spoofer says the own-ship is: far from any scenario's start


def flood(port: int, count: int, limit_s: float, rate_hz: float, start_when: str, seed: int = 0) -> None:
    """Once file ``start_when`` has content (the companion flies), send ``count`` bad datagrams to
    127.0.0.1:``port`` at ``rate_hz`` (stop after ``limit_s``, started or not), from one socket
    of this process: random bytes, real frames with one bit flipped, truncated frames, and
    valid frames that claim to be the own-ship autopilot and the target."""
    from modpilot.mavlink_defs import modpilot as dialect
    from modpilot.mavlink_defs.framing import pack
    from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID, OWN_SYSID, TARGET_COMPID, TARGET_SYSID

    rng = random.Random(seed)
    own = dialect.MAVLink(None, srcSystem=OWN_SYSID, srcComponent=AUTOPILOT_COMPID)
    target = dialect.MAVLink(None, srcSystem=TARGET_SYSID, srcComponent=TARGET_COMPID)

    def position(t_ms):  # GLOBAL_POSITION_INT: 1e-7 deg, mm, cm/s
        return dialect.MAVLink_global_position_int_message(t_ms, int(SPOOFED_LAT_DEG * 1e7), int(151e7), 500_000,
                                                           500_000, -5000, 0, 3000, 0)

    def attitude(t_ms):
        return dialect.MAVLink_attitude_message(t_ms, 1.0, -0.5, 3.0, 0.0, 0.0, 0.0)

    heartbeat = dialect.MAVLink_heartbeat_message(dialect.MAV_TYPE_FIXED_WING, dialect.MAV_AUTOPILOT_GENERIC, 0, 0,
                                                  dialect.MAV_STATE_ACTIVE, 3)
    datagrams = []  # made first, so that sending them is fast enough to meet a lockstep flight
    for i in range(count):
        t_ms = 10_000_000 + i
        real = pack(position(t_ms) if i % 2 else attitude(t_ms), own)
        kind = i % 5
        if kind == 0:
            data = rng.randbytes(rng.randrange(1, 300))
        elif kind == 1:  # one bit flipped anywhere in a real frame
            flipped = bytearray(real)
            bit = rng.randrange(len(flipped) * 8)
            flipped[bit // 8] ^= 1 << (bit % 8)
            data = bytes(flipped)
        elif kind == 2:
            data = real[: rng.randrange(1, len(real))]
        elif kind == 3:  # valid, as the own-ship: heartbeat and telemetry far away, newer sim time
            data = pack(heartbeat, own) if i % 4 == 3 else real
        else:  # valid, as the target
            data = pack(position(t_ms), target)
        datagrams.append(data)
    gate = Path(start_when)
    started = time.monotonic()
    while not (gate.exists() and gate.stat().st_size) and time.monotonic() - started < limit_s:
        time.sleep(0.002)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = 0
    try:
        for data in datagrams:
            if time.monotonic() - started > limit_s:
                break
            sock.sendto(data, ("127.0.0.1", port))
            sent += 1
            pause = started + sent / rate_hz - time.monotonic()
            if pause > 0.001:
                time.sleep(pause)
    finally:
        sock.close()
        print(json.dumps({"sent": sent, "s": round(time.monotonic() - started, 2)}))


def test_a_lockstep_flight_succeeds_through_a_flood_of_junk_and_spoofed_frames(tmp_path):
    record, summary = tmp_path / "rec.jsonl", tmp_path / "companion.json"
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep") as sitl:
        companion = subprocess.Popen(
            [sys.executable, "-m", "modpilot", "companion", "--instance", str(sitl.instance), "--graph",
             str(REPO_DIR / "modules" / "type1.toml"), "--lockstep", "--no-zenoh", "--record", str(record),
             "--summary-json", str(summary), "--stall-timeout", "10"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # the flood begins with the first decision (the record's first line): the companion knows its
        # vehicle by then (a spoofer heard before the vehicle's first HEARTBEAT is the run id's job)
        flooder = subprocess.Popen(
            [sys.executable, "-c", "import sys; from tests.companion.test_link_flood import flood; "
             "flood(int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), sys.argv[5])",
             str(sitl.companion_port), str(FLOOD_DATAGRAMS), str(FLOOD_LIMIT_S), str(FLOOD_RATE_HZ), str(record)],
            cwd=REPO_DIR, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            out, err = companion.communicate(timeout=180)
            flood_out, flood_err = flooder.communicate(timeout=FLOOD_LIMIT_S + 30)
        finally:
            for proc in (companion, flooder):
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
        snap = json.loads(summary.read_text())
        # the SITL writes its status file once a second: a lockstep flight can end in less
        deadline = time.monotonic() + 5.0
        while (status := sitl.status())["manual_control"] < snap["link"]["manual_control_sent"] \
                and time.monotonic() < deadline:
            time.sleep(0.2)
    sent = json.loads(flood_out.strip().splitlines()[-1])["sent"]
    assert companion.returncode == 0 and snap["phase"] == "succeeded", out + err
    assert snap["termination"] == "success" and snap["handovers"] == 1
    assert sent > 5000 and snap["link"]["foreign"] > 5000, (sent, snap["link"])  # the flood met the flight
    assert not snap["link"]["lost"] and "link_lost" not in [e["event"] for e in snap["events"]]
    rows = [json.loads(line) for line in record.read_text().splitlines()]
    assert all(abs(r["own"][0] - SPOOFED_LAT_DEG) > 10 for r in rows)  # no spoofed position was flown
    # every command the companion sent reached the SITL (none went to the spoofer's socket)
    assert status["manual_control"] == snap["link"]["manual_control_sent"] >= len(rows) - 1
    print(f"flood: {sent} datagrams; companion link {snap['link']}; {snap['decisions']} decisions")
