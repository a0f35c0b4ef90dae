"""A real companion process over the SITL's degraded companion stream (``modpilot sitl --link``).

Late, sparse, interrupted telemetry is a link the pilot flies through: the stream keeps its
rhythm and its dropouts freeze what it carries, so the companion's watchdog stays quiet and a
lockstep flight never stalls. Telemetry that stops altogether is a lost link: the watchdog
stops the commands and the vehicle's failsafe holds the aircraft, until the link returns.
"""
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from modpilot.mavlink_defs.modes import CustomMode
from tests.mavtools import MavPeer, SitlProcess, UdpRelay, fresh_instance

pytestmark = pytest.mark.slow

LAW = str(Path(__file__).resolve().parents[2] / "modules" / "baseline" / "pursuit-track")
LINK = {"own_delay_s": 0.4, "target_delay_s": 1.0, "target_report_hz": 1.0, "dropouts_per_min": 12.0,
        "dropout_s": [0.6, 1.6], "own_noise_grade": 1.0, "target_noise_grade": 1.0}


def companion(instance, *args):
    return subprocess.Popen([sys.executable, "-m", "modpilot", "companion", "--instance", str(instance), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_lockstep_companion_flies_on_through_late_sparse_and_interrupted_telemetry(tmp_path):
    decisions = 200  # 40 s of sim time: several dropouts of 0.6-1.6 s
    record = tmp_path / "rec.jsonl"
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep", "--link", json.dumps(LINK)) as sitl:
        proc = companion(sitl.instance, "--module", LAW, "--lockstep", "--no-zenoh", "--record", str(record),
                         "--max-decisions", str(decisions))
        out, err = proc.communicate(timeout=300)
        status = sitl.final_status()
    assert proc.returncode in (0, 1), out + err  # the mission's end or --max-decisions: never an error (2)
    rows = [json.loads(line) for line in record.read_text().splitlines()]
    assert len(rows) == decisions and status["manual_control"] >= decisions
    t_ms = [r["t_ms"] for r in rows]
    assert t_ms == [200 * k for k in range(decisions)]  # one decision per agent step, none skipped
    # the dropouts: the own-ship's picture (noisy: new in every message) frozen for 3 or more decisions
    frozen, run = 0, 0
    for a, b in zip(rows, rows[1:]):
        run = run + 1 if a["own"] == b["own"] else 0
        frozen += run == 2
    assert frozen >= 2, "no dropout seen in 40 s at 12 per minute"
    # the target's reports: a new one at whole seconds (1 Hz), each held with its noise -- or, at once,
    # the newest when a dropout ends (the own-ship's picture was frozen up to then)
    changes = [i for i in range(2, decisions) if rows[i]["target"] != rows[i - 1]["target"]]
    assert 20 <= len(changes) <= 40 + frozen
    for i in changes:
        assert t_ms[i] % 1000 == 0 or rows[i - 1]["own"] == rows[i - 2]["own"], t_ms[i]


def test_telemetry_that_stops_altogether_trips_the_watchdog_and_the_failsafe_holds_the_vehicle(tmp_path):
    other = fresh_instance()  # the companion's own ports: the relay between them is the radio
    with SitlProcess(tmp_path, "--scenario", "track", "--link", json.dumps(LINK)) as sitl, \
            UdpRelay(sitl.instance, other) as radio, MavPeer(sitl.gcs_port, 255, 190) as gcs:
        proc = companion(other, "--module", LAW, "--no-zenoh", "--max-decisions", "5000")
        try:
            heard: list = []

            def listen_until(condition, seconds: float) -> bool:
                deadline = time.monotonic() + seconds
                while not condition():
                    if time.monotonic() > deadline or proc.poll() is not None:
                        return condition()
                    heard.extend(gcs.recv(0.1))
                return True

            def failsafe_shown(since: int) -> bool:
                return any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1
                           and m.custom_mode == CustomMode.FAILSAFE for m in heard[since:])

            def text(since: int, words: str) -> bool:
                return any(m.get_type() == "STATUSTEXT" and words in m.text for m in heard[since:])

            # the companion flies through the degraded link: MANUAL_CONTROL goes up at 20 Hz
            assert listen_until(lambda: len(radio.manual_control_wall) >= 100, 120), proc.poll()
            before = len(heard)
            cut_at = time.monotonic()
            radio.cut()  # the vehicle's telemetry stops arriving altogether
            assert listen_until(lambda: failsafe_shown(before), 30), "no failsafe after the telemetry stopped"
            assert text(before, "Failsafe: no MANUAL_CONTROL")
            # the watchdog (0.5 s of stale telemetry) stopped the commands; nothing goes up while the link is down
            assert radio.manual_control_wall[-1] - cut_at < 3.0
            held_from = len(heard)
            listen_until(lambda: False, 4.0)
            assert not [t for t in radio.manual_control_wall if t > cut_at + 3.0]
            # the failsafe holds it: wings level, the heartbeats say who flies
            attitude = [m for m in heard[held_from:] if m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1]
            assert attitude and abs(math.degrees(attitude[-1].roll)) < 5.0
            heartbeats = [m for m in heard if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
            assert heartbeats[-1].custom_mode == CustomMode.FAILSAFE
            # the link returns: the companion picks it up again and the vehicle hands the stick back
            back = len(heard)
            radio.restore()
            assert listen_until(lambda: text(back, "Failsafe cleared"), 60), "the companion did not resume"
            assert proc.poll() is None  # it waited for its vehicle and flies on
        finally:
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=30)
    assert proc.returncode in (0, 1, -signal.SIGTERM), out + err
