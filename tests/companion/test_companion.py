"""SITL and companion as two real processes on loopback; zenoh subscribers in the test process."""
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from modpilot.companion.missions import load_mission
from modpilot.companion.policy import Policy
from modpilot.companion.status import default_endpoint, make_config
from tests.mavtools import SitlProcess, fresh_instance
from modpilot.training.env import MissionEnv
from tests.tiny import tiny_module

pytestmark = pytest.mark.slow

REPO_DIR = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def track_module(tmp_path_factory):
    return tiny_module(tmp_path_factory.mktemp("track"), "track")


def companion(instance, *args):
    return subprocess.Popen([sys.executable, "-m", "modpilot", "companion", "--instance", str(instance), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_observations_over_the_wire_match_the_training_env(track_module, tmp_path):
    steps = 150
    # In-process: the training env, nominal start (noise 0), the same module, deterministic.
    policy = Policy(track_module)
    env = MissionEnv("uav_type1", ["track"], noise_scale=0.0)
    obs, _ = env.reset(seed=0)
    local, local_pos = [obs[-20:]], [(env.world.state.own.lat_deg, env.world.state.own.lon_deg,
                                      env.world.state.own.alt_m)]
    for _ in range(steps - 1):
        obs, _, terminated, truncated, _ = env.step(policy.act(obs))
        local.append(obs[-20:])
        s = env.world.state.own
        local_pos.append((s.lat_deg, s.lon_deg, s.alt_m))
        if terminated or truncated:
            break
    # Over the wire: SITL --lockstep and the companion, the same scenario and module.
    record = tmp_path / "rec.jsonl"
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep") as sitl:
        proc = companion(sitl.instance, "--module", str(track_module), "--lockstep", "--no-zenoh",
                         "--record", str(record), "--max-decisions", str(len(local)))
        out, err = proc.communicate(timeout=120)
    rows = [json.loads(line) for line in record.read_text().splitlines()]
    assert len(rows) >= len(local) - 1, out + err
    n = min(len(rows), len(local))
    wire = np.array([r["state"] for r in rows[:n]])
    ref = np.array(local[:n])
    # within the quantisation of the MAVLink fields (1e-7 deg, mm, cm/s; float32 attitude)
    assert np.abs(wire[:, :12] - ref[:, :12]).max() < 2e-3
    assert np.abs(wire[:, 12:] - ref[:, 12:]).max() < 2e-3
    # and the same module's trajectory stays close
    drift_m = max(abs(r["own"][2] - p[2]) for r, p in zip(rows[:n], local_pos[:n]))
    assert drift_m < 5.0


def _graph(tmp_path, approach_module, track_module):
    easy = tmp_path / "approach-easy.toml"  # an approach that succeeds at once: a handover after step 1
    easy.write_text(open(load_mission("approach").source).read().replace("distance_km = 8.0", "distance_km = 100.0"))
    graph = tmp_path / "graph.toml"
    graph.write_text(f'[[modules]]\nname = "module1"\npath = "{approach_module}"\nmission = "{easy}"\n\n'
                     f'[[modules]]\nname = "module2"\npath = "{track_module}"\nmission = "track"\n')
    return graph


def test_modular_mission_hands_over_reports_over_zenoh_and_mavlink(track_module, tmp_path):
    approach_module = tiny_module(tmp_path / "approach", "approach")
    graph = _graph(tmp_path, approach_module, track_module)
    events, statuses = [], []
    with SitlProcess(tmp_path, "--scenario", "approach+track", "--speed", "4") as sitl:
        inst = sitl.instance
        conf = make_config(inst, connect=default_endpoint(inst))
        conf.insert_json5("connect/exit_on_failure", "false")  # the companion is not up yet: retry
        conf.insert_json5("connect/timeout_ms", "-1")
        proc = companion(inst, "--graph", str(graph), "--max-decisions", "60", "--zenoh-wait", "10")
        with zenoh.open(conf) as session:
            session.declare_subscriber(f"modpilot/uav{inst}/mission/events",
                                       lambda s: events.append(json.loads(s.payload.to_string())))
            session.declare_subscriber(f"modpilot/uav{inst}/mission/status",
                                       lambda s: statuses.append(json.loads(s.payload.to_string())))
            alive = session.liveliness().declare_subscriber(f"modpilot/uav{inst}/companion", history=True)
            deadline = time.time() + 30
            while not statuses and time.time() < deadline:
                time.sleep(0.1)
            token = alive.recv()
            assert str(token.key_expr) == f"modpilot/uav{inst}/companion"
            answer = [json.loads(r.ok.payload.to_string()) for r in session.get(f"modpilot/uav{inst}/mission/status")]
            assert answer and answer[0]["vehicle"] == f"uav{inst}"
            proc.communicate(timeout=60)
            time.sleep(0.5)
            gone = alive.recv()  # the token disappears with the process
            assert gone.kind == zenoh.SampleKind.DELETE
        status = sitl.final_status()
    kinds = [e["event"] for e in events]
    assert kinds[:2] == ["started", "handover"], kinds
    handover = events[1]
    assert handover["from"] == "module1" and handover["to"] == "module2" and handover["steps"] == 1
    assert statuses[-1]["active_module"] == "module2" and statuses[-1]["handovers"] == 1
    assert status["links"]["companion"]["manual_control"] >= 1


def _subscriber_config(inst: int):
    conf = make_config(inst, connect=default_endpoint(inst))
    conf.insert_json5("connect/exit_on_failure", "false")  # the companion is not up yet: retry
    conf.insert_json5("connect/timeout_ms", "-1")
    return conf


def _wait_until(condition, seconds: float, proc=None) -> bool:
    """Poll ``condition()`` (events, not fixed sleeps: robust on a busy machine) until true or
    ``seconds`` pass; stop early if ``proc`` has exited."""
    deadline = time.time() + seconds
    while not condition():
        if time.time() > deadline or (proc is not None and proc.poll() is not None):
            return condition()
        time.sleep(0.05)
    return True


def test_telemetry_loss_trips_the_watchdog_and_recovers(track_module, tmp_path):
    events = []
    with SitlProcess(tmp_path, "--scenario", "track") as sitl:
        inst = sitl.instance
        # the companion is ended by the test: enough decisions for a slow, busy machine; it waits
        # (up to a minute) for our subscriber, so that no event is published before we listen
        proc = companion(inst, "--module", str(track_module), "--max-decisions", "3000", "--zenoh-wait", "60")
        try:
            with zenoh.open(_subscriber_config(inst)) as session:
                session.declare_subscriber(f"modpilot/uav{inst}/mission/events",
                                           lambda s: events.append(json.loads(s.payload.to_string())["event"]))
                assert _wait_until(lambda: "started" in events, 120, proc), events
                # a busy machine may trip the watchdog on its own: count only what follows the stop
                before = len(events)
                sitl.proc.send_signal(signal.SIGSTOP)  # the vehicle's stream stops
                try:  # the watchdog trips after 0.5 s of stale telemetry
                    assert _wait_until(lambda: "link_lost" in events[before:], 60, proc), events
                finally:
                    sitl.proc.send_signal(signal.SIGCONT)
                lost = before + events[before:].index("link_lost")
                assert _wait_until(lambda: "link_regained" in events[lost:], 60, proc), events
                assert proc.poll() is None  # it waited for the vehicle and flies on
        finally:
            proc.terminate()
            out, err = proc.communicate(timeout=30)
    assert proc.returncode in (0, 1, -signal.SIGTERM), out + err  # stopped by us, not by an error


def test_a_module_whose_contract_does_not_match_is_refused(track_module, tmp_path):
    bad = tmp_path / "bad-module"
    bad.mkdir()
    contract = json.loads((track_module / "module.json").read_text())
    contract["observation_version"] = 99
    (bad / "module.json").write_text(json.dumps(contract))
    (bad / "model.zip").write_bytes((track_module / "model.zip").read_bytes())
    proc = companion(fresh_instance(), "--module", str(bad), "--no-zenoh", "--connect-timeout", "1")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "observation layout: module v99" in err and "this code v1" in err


def test_policy_acts_exactly_as_sb3_predict(track_module, tmp_path):
    from stable_baselines3 import SAC

    model = SAC.load(track_module / "model.zip", device="cpu")
    policy = Policy(track_module)  # from actor.pt, without SB3
    only_zip = tmp_path / "old"  # a module folder from before actor.pt: through SB3
    only_zip.mkdir()
    for name in ("module.json", "model.zip"):
        (only_zip / name).write_bytes((track_module / name).read_bytes())
    old = Policy(only_zip)
    assert policy._actor is not None and old._sb3 is not None
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs = rng.uniform(-1, 1, 100).astype(np.float32)
        expected, _ = model.predict(obs, deterministic=True)
        assert np.allclose(policy.act(obs), expected, atol=1e-6)
        assert np.allclose(old.act(obs), expected, atol=1e-6)
    with pytest.raises(ValueError, match="expected \\(100,\\)"):
        policy.act(np.zeros(20, dtype=np.float32))


def test_the_companion_signs_when_given_the_key(track_module, tmp_path):
    key = tmp_path / "key.bin"
    key.write_bytes(bytes(range(32)))
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep", "--signing-key", str(key)) as sitl:
        proc = companion(sitl.instance, "--module", str(track_module), "--lockstep", "--no-zenoh",
                         "--signing-key", str(key), "--max-decisions", "20")
        proc.communicate(timeout=60)
        status = sitl.final_status()
    c = status["links"]["companion"]
    assert status["manual_control"] >= 19 and not c.get("unsigned") and not c.get("bad_signature")


# a guidance law (no network to load) and the long approach from 70 km: thousands of decisions
PURSUIT_APPROACH = REPO_DIR / "modules" / "baseline" / "pursuit-approach"


def test_a_stalled_lockstep_flight_ends_with_its_reason_within_seconds(tmp_path):
    events, statuses = [], []
    record = tmp_path / "rec.jsonl"
    with SitlProcess(tmp_path, "--scenario", "approach", "--lockstep") as sitl:
        inst = sitl.instance
        proc = companion(inst, "--module", str(PURSUIT_APPROACH), "--lockstep", "--stall-timeout", "2",
                         "--zenoh-wait", "60", "--record", str(record))
        try:
            with zenoh.open(_subscriber_config(inst)) as session:
                session.declare_subscriber(f"modpilot/uav{inst}/mission/events",
                                           lambda s: events.append(json.loads(s.payload.to_string())))
                session.declare_subscriber(f"modpilot/uav{inst}/mission/status",
                                           lambda s: statuses.append(json.loads(s.payload.to_string())))
                assert _wait_until(lambda: record.exists() and record.stat().st_size, 120, proc), events
                sitl.proc.send_signal(signal.SIGSTOP)  # mid-flight: the SITL waits for nothing any more
                stopped = time.monotonic()
                try:
                    out, err = proc.communicate(timeout=60)
                finally:
                    sitl.proc.send_signal(signal.SIGCONT)
                ended_s = time.monotonic() - stopped
                time.sleep(0.5)  # the last status on its way
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 2, out + err
    assert ended_s < 15, ended_s  # 2 s of --stall-timeout and a little
    assert "error: lockstep flight stalled: no new telemetry for" in err and "is the SITL stopped" in err, err
    stalled = [e for e in events if e["event"] == "stalled"]
    assert stalled and stalled[0]["reason"].startswith("lockstep flight stalled"), events
    assert statuses[-1]["phase"] == "stopped" and statuses[-1]["reason"] == stalled[0]["reason"]


@pytest.mark.parametrize("aircraft, modules", [("uav_type1", ["pursuit-approach", "pursuit-track"]),
                                               ("uav_type2", ["pursuit-approach", "pursuit-track"])])
def test_without_modules_the_companion_flies_the_shipped_graph_of_the_vehicles_aircraft(aircraft, modules, tmp_path):
    summary = tmp_path / "companion.json"
    with SitlProcess(tmp_path, "--aircraft", aircraft, "--scenario", "track", "--lockstep") as sitl:
        proc = companion(sitl.instance, "--lockstep", "--no-zenoh", "--max-decisions", "5",
                         "--summary-json", str(summary))
        out, err = proc.communicate(timeout=120)
    snap = json.loads(summary.read_text())
    assert snap["aircraft"] == aircraft and snap["decisions"] == 5, out + err
    assert snap["events"][0]["event"] == "started" and snap["events"][0]["modules"] == modules
    assert f"flew {aircraft}'s shipped modules: {modules[0]} (approach-hold) -> {modules[1]} (track-hold)" in out


def test_a_vehicle_whose_aircraft_has_no_shipped_modules_is_refused(tmp_path):
    with SitlProcess(tmp_path, "--aircraft", "f16", "--scenario", "track", "--lockstep") as sitl:
        started = time.monotonic()
        proc = companion(sitl.instance, "--lockstep", "--no-zenoh")
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, out + err
    assert time.monotonic() - started < 45
    assert "error: the vehicle reports MP_AIRCRAFT = 0: no shipped modules for an aircraft without a code" in err
    assert "expected one of ['uav_type1', 'uav_type2'] (or --graph FILE / --module DIR)" in err


# ---------------------------------------------------------------- flight modes
BASELINE = REPO_DIR / "modules" / "baseline"


def _in_mode(tmp_path, module: str, mode: str) -> Path:
    """A copy of a shipped guidance module whose contract names flight mode ``mode``."""
    folder = tmp_path / f"{module}-{mode}"
    shutil.copytree(BASELINE / module, folder)
    contract = json.loads((folder / "module.json").read_text())
    (folder / "module.json").write_text(json.dumps({**contract, "flight_mode": mode}))
    if mode == "stabilised":  # the law then commands attitudes: as shares of the vehicle's limits
        with open(folder / "guidance.toml", "a") as toml:
            toml.write("\n[stabilised]\nroll_limit_deg = 45.0\npitch_limit_deg = 15.0\n")
    return folder


def test_a_module_whose_flight_mode_the_vehicle_denies_does_not_fly(tmp_path):
    module = _in_mode(tmp_path, "pursuit-track", "stabilised")
    summary = tmp_path / "companion.json"
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep", "--modes", "manual") as sitl:
        proc = companion(sitl.instance, "--module", str(module), "--lockstep", "--no-zenoh",
                         "--summary-json", str(summary))
        out, err = proc.communicate(timeout=120)
        status = sitl.status()
    assert proc.returncode == 2, out + err
    reason = (f"module {module.name} flies in the stabilised mode and the vehicle answered MAV_CMD_DO_SET_MODE "
              "with DENIED (expected ACCEPTED): not flying it; the vehicle's failsafe holds it")
    assert f"error: {reason}" in err and len([line for line in err.splitlines() if line.strip()]) == 1, err
    snap = json.loads(summary.read_text())
    assert snap["reason"] == reason and snap["decisions"] == 0 and snap["flight_mode"] is None
    assert status["manual_control"] == 0 and status["flight_mode"] == "manual"


def test_the_companion_sets_each_modules_flight_mode_before_it_flies(tmp_path):
    easy = tmp_path / "approach-easy.toml"  # an approach that succeeds at once: a handover after step 1
    easy.write_text(open(load_mission("approach").source).read().replace("distance_km = 8.0", "distance_km = 100.0"))
    graph = tmp_path / "graph.toml"
    graph.write_text(f'[[modules]]\nname = "module1"\npath = "{BASELINE / "pursuit-approach"}"\nmission = "{easy}"\n\n'
                     f'[[modules]]\nname = "module2"\npath = "{_in_mode(tmp_path, "pursuit-track", "stabilised")}"\n'
                     'mission = "track"\n')
    summary = tmp_path / "companion.json"
    with SitlProcess(tmp_path, "--scenario", "approach+track", "--lockstep") as sitl:
        proc = companion(sitl.instance, "--graph", str(graph), "--lockstep", "--no-zenoh", "--max-decisions", "10",
                         "--summary-json", str(summary))
        out, err = proc.communicate(timeout=120)
        status = sitl.final_status()
    snap = json.loads(summary.read_text())
    kinds = [e["event"] for e in snap["events"]]
    assert kinds[:3] == ["started", "handover", "flight_mode"], (kinds, out + err)
    assert snap["events"][0]["flight_mode"] == "manual"  # module1's, set before it flew
    assert snap["events"][2]["module"] == "module2" and snap["events"][2]["mode"] == "stabilised"
    assert snap["flight_mode"] == "stabilised" and status["flight_mode"] == "stabilised"
    assert snap["decisions"] == 10 and status["manual_control"] == 10
