"""The SITL's degraded companion stream (``modpilot sitl --link``) over real UDP, against the truth and the env.

One link model (``sitl.link_model``) runs in the training env and on the SITL's companion
stream: the own-ship 0.4 s late, the target's reports 1.0 s late at 1 Hz. The ground-station
stream carries the truth; the companion stream must lag it by exactly those amounts, the
target's reported position must change once per second, and the env, flown with the same
sticks, must show its pilot the same picture.
"""
import json

import numpy as np
import pytest

from modpilot.mavlink_defs import modpilot as mav
from modpilot.mavlink_defs.telemetry import deg7
from modpilot.sitl.link_model import LinkModel
from modpilot.training.env import MissionEnv
from tests.mavtools import MavPeer, SitlProcess

pytestmark = pytest.mark.slow

LINK = {"own_delay_s": 0.4, "target_delay_s": 1.0, "target_report_hz": 1.0}
OWN_DELAY_MS, TARGET_DELAY_MS, REPORT_MS = 400, 1000, 1000
THROTTLE = 650  # MANUAL_CONTROL.z: 0.65 throttle, stick and pedal neutral


def positions(messages, kind="GLOBAL_POSITION_INT") -> dict:
    """(sysid, time_boot_ms) -> (lat, lon) of each GLOBAL_POSITION_INT (1e-7 deg)."""
    return {(m.get_srcSystem(), m.time_boot_ms): (m.lat, m.lon) for m in messages if m.get_type() == kind}


def shown_at(t_ms: int, delay_ms: int, period_ms: int = 0) -> int:
    """The sim time (ms) whose truth a receiver shows at ``t_ms``: the newest report at least ``delay_ms`` old."""
    seen = t_ms - delay_ms
    if period_ms:
        seen = (seen // period_ms) * period_ms
    return max(0, seen)


def fly_lockstep(tmp_path, steps: int):
    """The test plays the companion (constant stick, one MANUAL_CONTROL per period) and a ground station."""
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep", "--link", json.dumps(LINK)) as sitl, \
            MavPeer(sitl.companion_port) as comp, MavPeer(sitl.gcs_port, 255, 190) as gcs:
        comp.wait_for_vehicle()
        got_comp, got_gcs = comp.recv(0.3), []
        for k in range(steps):
            comp.manual_control(x=0, y=0, z=THROTTLE, r=0)
            got_comp += comp.recv(5.0, until=lambda m: m.get_type() == "ATTITUDE" and m.get_srcSystem() == 1
                                  and m.time_boot_ms >= 200 * (k + 1))
            got_gcs += gcs.recv(0.01)
        got_comp += comp.recv(0.3)
        got_gcs += gcs.recv(0.5)
        status = sitl.status()
    return got_comp, got_gcs, status


def check_lags(got_comp, got_gcs, times_ms):
    comp, truth = positions(got_comp), positions(got_gcs)
    checked = 0
    for t in times_ms:
        if (1, t) in comp and (1, shown_at(t, OWN_DELAY_MS)) in truth:
            assert comp[(1, t)] == truth[(1, shown_at(t, OWN_DELAY_MS))], t  # the own-ship 0.4 s late
            checked += 1
        if (2, t) in comp and (2, shown_at(t, TARGET_DELAY_MS, REPORT_MS)) in truth:
            assert comp[(2, t)] == truth[(2, shown_at(t, TARGET_DELAY_MS, REPORT_MS))], t  # reports 1 s late, 1 Hz
            checked += 1
    assert checked > len(times_ms)  # both aircraft, most instants
    # the target's reported position changes once per second, at whole seconds
    reported = sorted((t, p) for (sysid, t), p in comp.items() if sysid == 2)
    changes = [t for (t0, p0), (t, p) in zip(reported, reported[1:]) if p != p0]
    assert changes and all(t % REPORT_MS == 0 for t in changes), changes
    assert all(b - a == REPORT_MS for a, b in zip(changes, changes[1:])), changes
    # the ground station's picture is the truth: the target moves every message
    true_target = sorted((t, p) for (sysid, t), p in truth.items() if sysid == 2 and t > 0)
    assert all(p != p0 for (_, p0), (_, p) in zip(true_target, true_target[1:]))
    # ADSB_VEHICLE carries the same held report, tslc its age in whole seconds
    adsb = [m for m in got_comp if m.get_type() == "ADSB_VEHICLE"]
    assert adsb and max(m.tslc for m in adsb) >= 1 and all(m.tslc <= 2 for m in adsb)


def test_the_companion_stream_lags_the_truth_as_the_env_link_does_in_lockstep(tmp_path):
    steps = 40  # 8 s of sim time
    got_comp, got_gcs, status = fly_lockstep(tmp_path, steps)
    assert status["link"]["own_delay_s"] == 0.4 and status["link"]["target_report_hz"] == 1.0
    check_lags(got_comp, got_gcs, [200 * k for k in range(steps + 1)])
    # the env, same scenario and sticks, the same link model: its pilot sees what came over the wire
    env = MissionEnv("uav_type1", ["track"], noise_scale=0.0, sensor=LinkModel(**LINK))
    env.reset(seed=0)
    wire = positions(got_comp)
    seen = {0: env.seen}
    for k in range(1, steps + 1):
        env.step(np.array([0.0, 0.0, THROTTLE / 1000, 0.0], dtype=np.float32))
        seen[200 * k] = env.seen
    compared = 0
    for t, (own, target) in seen.items():
        if (2, t) in wire:  # the target is kinematic: the same to the last bit, then rounded to 1e-7 deg
            assert wire[(2, t)] == (deg7(target.lat_deg), deg7(target.lon_deg)), t
            compared += 1
        if (1, t) in wire:  # the same JSBSim flight from the same sticks
            assert abs(wire[(1, t)][0] - deg7(own.lat_deg)) <= 1 and abs(wire[(1, t)][1] - deg7(own.lon_deg)) <= 1, t
            compared += 1
    assert compared >= 2 * steps


def test_the_companion_stream_lags_the_truth_in_real_time(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "4", "--link", json.dumps(LINK)) as sitl, \
            MavPeer(sitl.companion_port) as comp, MavPeer(sitl.gcs_port, 255, 190) as gcs:
        comp.wait_for_vehicle()
        got_comp, got_gcs = [], []
        for _ in range(60):  # 3 s of wall time: 12 s of sim time, both streams read in turn
            got_comp += comp.recv(0.025)
            got_gcs += gcs.recv(0.025)
        got_comp += comp.recv(0.2)
        got_gcs += gcs.recv(0.2)
    times = sorted({t for (sysid, t) in positions(got_comp) if t >= 0})
    assert len(times) > 50 and all(t % 100 == 0 for t in times)  # GLOBAL_POSITION_INT at 10 Hz
    check_lags(got_comp, got_gcs, times)
    heartbeats = [m for m in got_gcs if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
    assert heartbeats and heartbeats[-1].type == mav.MAV_TYPE_FIXED_WING
