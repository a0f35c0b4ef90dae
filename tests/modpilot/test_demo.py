"""`modpilot demo` end to end, as a user runs it: real SITL and companion processes on loopback,
the shipped modules, zenoh on; and interrupted midway, leaving nothing behind."""
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from modpilot.mavlink_defs.identity import ports

import matplotlib.image
import pytest

from modpilot.records import read_flight
from tests.mavtools import fresh_instance

pytestmark = pytest.mark.slow


def demo(instance, out, *args):
    return subprocess.Popen([sys.executable, "-m", "modpilot", "demo", "--instance", str(instance), "--out",
                             str(out), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _processes_of(instance: int) -> list[str]:
    """Command lines of modpilot processes still running for this instance."""
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if "modpilot" in cmd and f"--instance {instance} " in cmd + " " and " -m modpilot " in cmd:
            found.append(cmd)
    return found


def _ports_free(instance: int) -> bool:
    p = ports(instance)
    for kind, port in ((socket.SOCK_DGRAM, p.companion), (socket.SOCK_DGRAM, p.gcs), (socket.SOCK_STREAM, p.zenoh)):
        with socket.socket(socket.AF_INET, kind) as s:
            if kind == socket.SOCK_STREAM:  # closed connections may linger in TIME_WAIT: not a bound port
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def test_demo_flies_the_shipped_modules_and_writes_the_flight(tmp_path):
    inst = fresh_instance()
    # the short way: the tracking start (8 km behind), where the approach module's condition
    # holds within seconds and it hands over to the tracking module
    proc = demo(inst, tmp_path / "out", "--scenario", "track", "--quiet")
    out, err = proc.communicate(timeout=600)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert proc.returncode == summary["exit_code"], out + err
    assert summary["result"] == "success" and proc.returncode == 0, out + err + json.dumps(summary)
    assert "mission SUCCESS" in out and "pursuit-approach -> pursuit-track" in out
    assert summary["modules"] == ["pursuit-approach", "pursuit-track"] and len(summary["handovers"]) == 1
    assert summary["handovers"][0]["from"] == "pursuit-approach" and summary["manual_control_received"] > 100
    assert summary["sim_s"] > 10 and summary["final"]["D_m"] < 3000
    flight = read_flight(summary["files"]["tlog"])
    assert flight.names == ["pursuit-approach", "pursuit-track"] and {s["phase"] for s in flight.samples} == {0, 1}
    assert abs(flight.samples[-1]["t_s"] - summary["sim_s"]) < 2.0
    assert matplotlib.image.imread(summary["files"]["plot"]).shape[:2] == (880, 1650)
    acmi = Path(summary["files"]["acmi"]).read_text()
    assert acmi.startswith("FileType=text/acmi/tacview\nFileVersion=2.2\n") and "pursuit-track flying" in acmi
    assert not _processes_of(inst), _processes_of(inst)
    assert _ports_free(inst)


def test_the_plan_demo_flies_goto_goto_approach_track_return_and_marks_each_item(tmp_path):
    inst = fresh_instance()
    proc = demo(inst, tmp_path / "out", "--plan", "modules/plans/demo.waypoints", "--quiet")
    out, err = proc.communicate(timeout=600)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["result"] == "success" and proc.returncode == 0, out + err + json.dumps(summary)
    plan = summary["plan"]
    assert plan["items"] == ["waypoint", "waypoint", "follow", "return"]
    assert plan["modules_flown"] == ["goto", "goto", "pursuit-approach", "pursuit-track", "return"]
    assert [r["seq"] for r in plan["reached"]] == [0, 1, 2, 3] and len(summary["handovers"]) == 1
    assert "goto -> goto -> pursuit-approach -> pursuit-track -> return" in out and "item 3 (return)" in out
    flight = read_flight(summary["files"]["tlog"])
    assert [r["seq"] for r in flight.reached] == [0, 1, 2, 3]  # the vehicle's MISSION_ITEM_REACHED, recorded
    assert {flight.names[p] for p in {s["phase"] for s in flight.samples}} == {
        "goto", "pursuit-approach", "pursuit-track", "return"}  # each leg coloured by its module
    assert matplotlib.image.imread(summary["files"]["plot"]).shape[:2] == (880, 1650)
    assert not _processes_of(inst) and _ports_free(inst)


def test_a_bad_plan_or_plan_with_a_graph_is_refused_before_anything_starts(tmp_path):
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0 0 3 16 0 0 0 0 4.6 3.5 0\n")
    for args, says in [(("--plan", str(bad)), "line 2 has 11 fields: expected 12"),
                       (("--plan", "modules/plans/demo.waypoints", "--graph", "modules/type1.toml"),
                        "--plan flies the plan graph's modules: give --plan-graph, not --graph"),
                       (("--plan", "modules/plans/demo.waypoints", "--aircraft", "uav_type2", "--plan-graph",
                         "modules/type1-plan.toml"), "uav_type1")]:
        proc = demo(fresh_instance(), tmp_path / "out", *args)
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 2 and says in err and "Traceback" not in err, out + err
        assert not (tmp_path / "out").exists()


def test_interrupting_the_demo_stops_every_process_and_frees_the_ports(tmp_path):
    inst = fresh_instance()
    proc = demo(inst, tmp_path / "out", "--quiet")  # the full approach: minutes of flying left
    tlog = tmp_path / "out" / "flight.tlog"
    deadline = time.time() + 120
    while not (tlog.exists() and tlog.stat().st_size > 50_000) and time.time() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    assert tlog.exists(), "the demo never started flying"
    children = [c for c in _processes_of(inst) if " modpilot demo " not in c]
    assert len(children) == 2, children  # SITL and companion, both ours, both running
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, out + err
    assert "interrupted" in out
    assert not _processes_of(inst)
    assert _ports_free(inst)


def _pid_of(instance: int, command: str) -> int | None:
    """The pid of this instance's `python -m modpilot <command>` process, if one runs."""
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if f" -m modpilot {command} " in cmd and f"--instance {instance} " in cmd + " ":
            return int(pid)
    return None


def _stop_a_child_mid_flight(proc, inst: int, tlog: Path, child: str) -> tuple[str, str, float]:
    """SIGSTOP the demo's ``child`` ("sitl" or "companion") once the flight is under way; the
    demo's (out, err) and the seconds it took to end after that. The child is always resumed."""
    pid = None
    try:
        deadline = time.time() + 120
        while not (tlog.exists() and tlog.stat().st_size > 50_000) and time.time() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.2)
        pid = _pid_of(inst, child)
        assert pid is not None, _processes_of(inst)
        os.kill(pid, signal.SIGSTOP)  # mid-flight: it answers nothing any more
        stopped = time.monotonic()
        out, err = proc.communicate(timeout=120)
        return out, err, time.monotonic() - stopped
    finally:
        if pid is not None:
            try:
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_a_stalled_flight_ends_the_demo_with_its_reason_within_seconds(tmp_path):
    inst = fresh_instance()
    proc = demo(inst, tmp_path / "out", "--quiet")  # the full approach: minutes of flying left
    out, err, ended_s = _stop_a_child_mid_flight(proc, inst, tmp_path / "out" / "flight.tlog", "sitl")
    assert proc.returncode == 2, out + err
    assert ended_s < 30, ended_s  # the companion's 5 s stall timeout, then both stopped
    assert "error: the companion stopped: lockstep flight stalled: no new telemetry for" in err, err
    assert "mission FAILURE" not in out
    assert not _processes_of(inst), _processes_of(inst)  # the stopped SITL too
    assert _ports_free(inst)


def test_a_hung_companion_ends_the_demo_by_its_own_stall_watchdog(tmp_path):
    inst = fresh_instance()
    proc = demo(inst, tmp_path / "out", "--quiet", "--stall-timeout", "4")
    out, err, ended_s = _stop_a_child_mid_flight(proc, inst, tmp_path / "out" / "flight.tlog", "companion")
    assert proc.returncode == 2, out + err
    assert ended_s < 30, ended_s
    assert "error: the flight stalled: sim time" in err and "has not advanced for" in err, err
    assert not _processes_of(inst), _processes_of(inst)
    assert _ports_free(inst)
