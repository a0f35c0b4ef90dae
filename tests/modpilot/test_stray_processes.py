"""Stray processes (issue 16): a leftover `modpilot sitl` or `modpilot companion` on the ports of
a run gives a clear error within seconds, exit 2, never a flight of the wrong vehicle.

Real processes on loopback, on instance 37 (no other test uses it), one test at a time.
"""
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from modpilot.mavlink_defs.identity import ports
from tests.mavtools import SitlProcess

pytestmark = pytest.mark.slow

STRAY_INSTANCE = 37
REPO_DIR = Path(__file__).resolve().parents[2]
PURSUIT_TRACK = REPO_DIR / "modules" / "baseline" / "pursuit-track"  # a guidance law: starts fast


def modpilot(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "modpilot", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "JSBSIM_DEBUG": "0"})


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
    proc.communicate()


def wait_bound(port: int, kind=socket.SOCK_DGRAM, seconds: float = 60.0) -> None:
    """Wait until someone holds local ``port`` (the stray is up)."""
    deadline = time.time() + seconds
    while time.time() < deadline:
        with socket.socket(socket.AF_INET, kind) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                return
        time.sleep(0.1)
    raise AssertionError(f"nobody bound port {port} within {seconds} s")


def _modpilot_processes_of(instance: int) -> dict[int, str]:
    """pid -> command line of the `python -m modpilot ... --instance N` processes still running."""
    found = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if " -m modpilot " in cmd and f"--instance {instance} " in cmd + " ":
            found[int(pid)] = cmd
    return found


def test_a_companion_refuses_a_vehicle_with_another_run_id(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep", "--run-id", "78",
                     instance=STRAY_INSTANCE) as sitl:
        started = time.monotonic()
        proc = modpilot("companion", "--instance", str(sitl.instance), "--module", str(PURSUIT_TRACK), "--lockstep",
                        "--no-zenoh", "--expect-run-id", "77")
        out, err = proc.communicate(timeout=60)
        status = sitl.status()
    assert proc.returncode == 2, out + err
    assert time.monotonic() - started < 30
    assert "reports MP_RUN_ID = 78, expected 77" in err and "a stray `modpilot sitl" in err, err
    assert status["manual_control"] == 0  # not one command went to the wrong vehicle


def test_a_stray_companion_holding_the_port_is_named_and_the_second_exits_2(tmp_path):
    stray = modpilot("companion", "--instance", str(STRAY_INSTANCE), "--module", str(PURSUIT_TRACK),
                     "--connect-timeout", "120")
    try:
        wait_bound(ports(STRAY_INSTANCE).companion)
        started = time.monotonic()
        second = modpilot("companion", "--instance", str(STRAY_INSTANCE), "--module", str(PURSUIT_TRACK))
        out, err = second.communicate(timeout=60)
        elapsed = time.monotonic() - started
        monitor_port = ports(STRAY_INSTANCE).gcs
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ground_station:  # a ground station holds 14550+
            ground_station.bind(("127.0.0.1", monitor_port))
            monitor = modpilot("monitor", "--instance", str(STRAY_INSTANCE), "--once", "--no-zenoh", "--wait", "1")
            mon_out, mon_err = monitor.communicate(timeout=60)
    finally:
        stop(stray)
    port = ports(STRAY_INSTANCE).companion
    assert second.returncode == 2 and elapsed < 30, out + err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: udp 127.0.0.1:{port} is in use by pid {stray.pid} ("), err
    assert "modpilot companion --instance 37" in lines[0]
    assert monitor.returncode == 2, mon_out + mon_err
    assert f"error: udp 127.0.0.1:{monitor_port} is in use by pid {os.getpid()} (" in mon_err, mon_err


def test_the_demo_with_a_stray_companion_says_who_holds_the_port_and_exits_2(tmp_path):
    stray = modpilot("companion", "--instance", str(STRAY_INSTANCE), "--module", str(PURSUIT_TRACK),
                     "--connect-timeout", "120")
    try:
        wait_bound(ports(STRAY_INSTANCE).companion)
        wait_bound(ports(STRAY_INSTANCE).zenoh, socket.SOCK_STREAM)
        started = time.monotonic()
        demo = modpilot("demo", "--instance", str(STRAY_INSTANCE), "--scenario", "track", "--quiet",
                        "--out", str(tmp_path / "out"))
        out, err = demo.communicate(timeout=120)
        elapsed = time.monotonic() - started
    finally:
        stop(stray)
    assert demo.returncode == 2 and elapsed < 60, out + err
    assert f"is in use by pid {stray.pid} (" in err and "modpilot companion --instance 37" in err, err
    assert "mission FAILURE" not in out
    assert "output" not in out and not (tmp_path / "out").exists()  # no folder named that is never made


def test_the_demo_with_a_stray_sitl_refuses_it_and_exits_2_with_the_reason(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "approach", instance=STRAY_INSTANCE) as stray:
        deadline = time.time() + 30
        while not stray.status_path.exists() and time.time() < deadline:  # the stray is flying
            time.sleep(0.1)
        started = time.monotonic()
        demo = modpilot("demo", "--instance", str(STRAY_INSTANCE), "--scenario", "track", "--quiet",
                        "--out", str(tmp_path / "out"))
        out, err = demo.communicate(timeout=180)
        elapsed = time.monotonic() - started
        left = _modpilot_processes_of(STRAY_INSTANCE)
        assert set(left) == {stray.proc.pid}, left  # the demo's own SITL and companion are gone
    assert demo.returncode == 2 and elapsed < 90, out + err
    # whichever notices first: the demo's SITL finds the stray's ports taken, or the demo's
    # companion finds the stray's MP_RUN_ID is not the demo's
    assert ("reports MP_RUN_ID = 0, expected" in err or f"is in use by pid {stray.proc.pid}" in err), out + err
    assert "mission FAILURE" not in out
    summary = tmp_path / "out" / "summary.json"
    assert not summary.exists() or json.loads(summary.read_text())["exit_code"] == 2
