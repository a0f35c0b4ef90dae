"""The ground-station monitor against a real SITL and companion (subprocesses on loopback, real
zenoh sessions); flight records from a real tlog drawn and exported."""
import json
import math
import subprocess
import sys
import time

import matplotlib.image
import pytest

from modpilot.acmi import write_acmi
from modpilot.flightplot import PANELS, flight_figure, plot_flight
from modpilot.monitor import LOST_AFTER_S, RATE_WINDOW_S, GroundStation, MonitorConfig
from modpilot.records import read_flight
from tests.mavtools import SitlProcess
from tests.tiny import tiny_module

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def track_module(tmp_path_factory):
    return tiny_module(tmp_path_factory.mktemp("track") / "tracker", "track")


def modpilot(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "modpilot", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _wait(gs, predicate, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        gs.poll(0.1)
        snap = gs.snapshot()
        if predicate(snap["vehicles"][0]):
            return snap["vehicles"][0]
    raise AssertionError(f"not seen within {seconds} s: {json.dumps(gs.snapshot()['vehicles'][0])[:1500]}")


def test_snapshot_reports_vehicle_target_and_companion_phase(track_module, tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl:
        inst = sitl.instance
        comp = modpilot("companion", "--instance", str(inst), "--module", str(track_module), "--zenoh-wait", "20",
                        "--max-decisions", "2000")
        try:
            with GroundStation(MonitorConfig(instances=[inst], record=str(tmp_path / "rec"))) as gs:
                _wait(gs, lambda v: (v["companion"]["status"] or {}).get("phase") == "flying", 60)
                # the CLI's one-shot JSON, from another process, beside the in-process monitor's zenoh
                # session (the MAVLink port is ours: a second listener gets the fan-out port only)
                once = modpilot("monitor", "--instance", str(inst), "--once", "--json", "--wait", "3",
                                "--listen", "127.0.0.1:1")  # no stream on port 1: exit 1, zenoh still seen
                out, err = once.communicate(timeout=60)
                assert once.returncode == 1, err
                cli = json.loads(out)["vehicles"][0]
                assert cli["companion"]["alive"] is True and cli["companion"]["status"]["phase"] == "flying"
                v = _wait(gs, lambda v: v["geometry"] is not None and v["mavlink"]["rates_hz"].get("ATTITUDE"), 10)
                # while we waited for the CLI nobody read our socket (real losses are counted);
                # from now on, reading all the time, nothing is lost
                dropped = v["mavlink"]["dropped"]
                gs.run_for(RATE_WINDOW_S + 1.0)  # and the backlog out of the rate window
                v = gs.snapshot()["vehicles"][0]
        finally:
            comp.terminate()
            comp.communicate(timeout=30)
    assert v["vehicle"] == f"uav{inst}" and v["mavlink"]["state"] == "ok"
    assert v["mavlink"]["dropped"] == dropped and v["mavlink"]["bad"] == 0
    own, tgt, status = v["own"], v["target"], v["companion"]["status"]
    # the track scenario: the target holds 25,000 ft ~8 km ahead (north); the UAV flies an
    # untrained module, so its altitude is compared with what the companion reports
    assert abs(tgt["alt_m"] - 7620) < 5 and abs(own["alt_m"] - status["alt_m"]) < 100
    assert tgt["lat_deg"] > own["lat_deg"]
    assert 1000 < v["geometry"]["D_m"] < 12000
    # the monitor's geometry (from MAVLink) agrees with what the companion reports (zenoh)
    assert abs(v["geometry"]["D_m"] - status["D_m"]) < 0.05 * status["D_m"] + 200
    assert status["active_module"] == "tracker" and status["mission"] == "track"
    assert v["mavlink"]["module"]["active_module"] == "tracker"  # relayed by the SITL over MAVLink
    # ATTITUDE: own-ship 20 Hz + target 10 Hz, GLOBAL_POSITION_INT: 10 + 10 Hz of sim time, at 2x
    rates = v["mavlink"]["rates_hz"]
    assert 1.3 < rates["ATTITUDE"] / rates["GLOBAL_POSITION_INT"] < 1.7 and 45 < rates["ATTITUDE"] < 75
    events = [json.loads(line) for line in (tmp_path / "rec" / "events.jsonl").read_text().splitlines()]
    assert any(e.get("event") == "started" for e in events)
    assert read_flight(tmp_path / "rec" / "monitor.tlog").samples  # what it heard, as a tlog


def test_monitor_survives_the_sitl_stopping_and_restarting(tmp_path):
    sitl = SitlProcess(tmp_path, "--scenario", "track")
    inst = sitl.instance
    with GroundStation(MonitorConfig(instances=[inst], zenoh=False)) as gs:
        try:
            _wait(gs, lambda v: v["mavlink"]["state"] == "ok" and v["own"] is not None, 30)
            sitl.stop()
            v = _wait(gs, lambda v: v["mavlink"]["state"] == "lost", LOST_AFTER_S + 5)
            assert any("telemetry lost" in e["text"] for e in v["events"])
            received = v["mavlink"]["received"]
            sitl = SitlProcess(tmp_path, "--scenario", "track", instance=inst)
            v = _wait(gs, lambda v: v["mavlink"]["state"] == "ok", 30)
            v = _wait(gs, lambda v: v["mavlink"]["received"] > received + 20, 10)
        finally:
            sitl.stop()
    texts = [e["text"] for e in v["events"]]
    assert any("telemetry back" in t for t in texts) and any("restarted" in t for t in texts)
    assert v["mavlink"]["dropped"] == 0  # a new vehicle's sequence is not counted as losses
    assert v["own"]["time_boot_ms"] < 20_000  # the new vehicle's clock, not the old one's


def test_a_recorded_flight_plots_and_exports_from_its_own_data(track_module, tmp_path):
    tlog, rec = tmp_path / "flight.tlog", tmp_path / "companion.jsonl"
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep", "--tlog", str(tlog)) as sitl:
        comp = modpilot("companion", "--instance", str(sitl.instance), "--module", str(track_module), "--lockstep",
                        "--no-zenoh", "--max-decisions", "150", "--record", str(rec))
        comp.communicate(timeout=120)
    flight = read_flight(tlog)
    decisions = [json.loads(line) for line in rec.read_text().splitlines()]
    assert len(flight.samples) >= 145  # lockstep: one GLOBAL_POSITION_INT per 0.2 s control period, 30 s
    assert flight.names[0] == "tracker"
    by_t = {round(s["t_s"] * 1000): s for s in flight.samples}
    matched = [(d, by_t[d["t_ms"]]) for d in decisions if d["t_ms"] in by_t]
    assert len(matched) > 100
    for d, s in matched:  # the tlog's positions are what the companion saw at that instant
        assert abs(d["own"][2] - s["own_alt_m"]) < 0.01 and abs(d["target"][0] - s["tgt_lat_deg"]) < 1e-6
    assert sum(1 for s in flight.samples if "throttle" in s) > 140  # the MANUAL_CONTROL received

    png = plot_flight(flight, tmp_path / "flight.png")
    assert matplotlib.image.imread(png).shape[:2] == (880, 1650)
    fig = flight_figure(flight)
    altitude_axes = fig.axes[1]
    assert altitude_axes.get_title().startswith(PANELS[0][0])
    assert list(altitude_axes.lines[0].get_ydata()) == [s["own_alt_m"] for s in flight.samples]
    controls_axes = fig.axes[6]
    assert [ln.get_label() for ln in controls_axes.lines] == ["aileron", "elevator", "rudder", "throttle"]

    acmi = write_acmi(flight, tmp_path / "flight.acmi", reference_unix_s=0)
    lines = acmi.read_text(encoding="utf-8").splitlines()
    assert lines[:3] == ["FileType=text/acmi/tacview", "FileVersion=2.2", "0,ReferenceTime=1970-01-01T00:00:00Z"]
    times = [float(ln[1:]) for ln in lines if ln.startswith("#")]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:])) and len(times) == len(flight.samples)
    assert abs(times[-1] - (flight.samples[-1]["t_s"] - flight.samples[0]["t_s"])) < 0.01
    own = [ln for ln in lines if ln.startswith("101,T=")]
    target = [ln for ln in lines if ln.startswith("102,T=")]
    assert len(own) == len(target) == len(times)
    assert "Name=modpilot UAV" in own[0] and "Color=Red" in target[0] and "Name=" not in own[1]
    lon, lat, alt, roll, pitch, yaw = (float(x) for x in own[-1].split(",")[1][2:].split("|"))
    last = flight.samples[-1]
    assert abs(lon - last["own_lon_deg"]) < 1e-6 and abs(lat - last["own_lat_deg"]) < 1e-6
    assert abs(alt - last["own_alt_m"]) < 0.1 and abs(yaw - last["own_heading_deg"]) < 0.1
    assert math.isfinite(roll) and math.isfinite(pitch)


def test_the_failsafe_is_seen_by_the_monitor_from_another_process(tmp_path):
    """No companion: after FS_TIMEOUT the SITL's failsafe flies and its HEARTBEAT custom_mode
    (MODPILOT_CUSTOM_MODE_FAILSAFE, one definition in the dialect) shows it in the monitor."""
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl:
        once = modpilot("monitor", "--instance", str(sitl.instance), "--once", "--json", "--wait", "4",
                        "--no-zenoh")
        out, err = once.communicate(timeout=60)
    assert once.returncode == 0, err
    vehicle = json.loads(out)["vehicles"][0]
    assert vehicle["mavlink"]["failsafe"] is True, json.dumps(vehicle)[:800]


def test_the_monitor_shows_a_plans_item_and_module_from_zenoh_and_from_mavlink(tmp_path):
    from rich.console import Console

    from modpilot.dashboard import render

    plan = tmp_path / "plan.waypoints"  # the track scenario starts at 4.5 N 3.5 E heading north
    plan.write_text("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\t4.58\t3.5\t0\t1\n1\t0\t2\t20\t0\t0\t0\t0\t0\t0\t0\t1\n")
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "4") as sitl:
        inst = sitl.instance
        comp = modpilot("companion", "--instance", str(inst), "--plan", str(plan), "--zenoh-wait", "20")
        try:
            with GroundStation(MonitorConfig(instances=[inst])) as gs:
                v = _wait(gs, lambda v: (v["companion"]["status"] or {}).get("item") == 0
                          and (v["mavlink"]["plan"] or {}).get("state") == "active", 60)
                console = Console(record=True, width=160)
                console.print(render(gs.snapshot()))
                shown = console.export_text()
                v = _wait(gs, lambda v: (v["mavlink"]["plan"] or {}).get("seq") == 1, 60)
        finally:
            comp.terminate()
            comp.communicate(timeout=30)
    assert "item 0 of 2 (waypoint) · goto flies it" in shown, shown
    assert v["mavlink"]["plan"]["total"] == 2 and v["mavlink"]["plan"]["auto"] is True
    assert any("plan item 0 reached" in str(e) for e in v["events"]), v["events"]
