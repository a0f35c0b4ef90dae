"""Benchmark the SITL vehicle over the wire (real processes, real UDP on loopback).

    python bench/sitl_speed.py [--steps 1000] [--realtime-s 60] [--speeds 1 2 5 10 20 40 80]

1. Lockstep: control steps/s of a minimal pymavlink companion in this process driving
   ``modpilot sitl --lockstep`` in another (send MANUAL_CONTROL, wait for the step's
   telemetry), against ``World.step`` in-process for the same 0.2 s control period,
   measured in the same run. Goal: ratio >= 0.5.
2. Real time: the SITL's lag of wall time behind sim time over ``--realtime-s`` at speed 1
   (p50 / p99 / max from its status), its CPU use and peak memory.
3. Speed factors: for each K, whether the SITL keeps pace (sim time / wall time) and the
   ATTITUDE stream its rate (messages per sim second).
"""
from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modpilot.mavlink_defs import modpilot as mav  # noqa: E402
from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID, COMPANION_COMPID, OWN_SYSID, ports  # noqa: E402

from modpilot.sitl import Controls, World  # noqa: E402

BASE_INSTANCE = 60


def start_sitl(instance: int, *args: str, status: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "modpilot", "sitl", "--instance", str(instance),
                             "--scenario", "track", "--status-file", str(status), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    proc.wait(10)


def peer(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    s.settimeout(10.0)
    return s


def in_process_steps_per_s(steps: int) -> float:
    world = World("uav_type1", "track", control_period_s=0.2)
    world.reset(seed=0)
    c = Controls(throttle_norm=world.trim.throttle_norm)
    t = time.perf_counter()
    for _ in range(steps):
        world.step(c)
    return steps / (time.perf_counter() - t)


def lockstep_steps_per_s(steps: int, tmp: Path) -> float:
    instance = BASE_INSTANCE
    sock = peer(ports(instance).companion)
    proc = start_sitl(instance, "--lockstep", status=tmp / "lockstep.json")
    decoder = mav.MAVLink(None)
    encoder = mav.MAVLink(None, srcSystem=OWN_SYSID, srcComponent=COMPANION_COMPID)
    addr = sock.recvfrom(65535)[1]  # the first telemetry: the vehicle is up
    sock.settimeout(0.05)
    try:  # drain the t = 0 picture
        while True:
            sock.recvfrom(65535)
    except socket.timeout:
        pass
    # A minimal companion asks for what it needs (own and target position and attitude,
    # one of each per 0.2 s control period) and turns the rest of its stream off.
    for msg_id in (mav.MAVLINK_MSG_ID_GPS_RAW_INT, mav.MAVLINK_MSG_ID_VFR_HUD, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                   mav.MAVLINK_MSG_ID_ADSB_VEHICLE):  # interval -1: off
        off = mav.MAVLink_command_long_message(OWN_SYSID, AUTOPILOT_COMPID, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                               msg_id, -1, 0, 0, 0, 0, 0)
        sock.sendto(bytes(off.pack(encoder)), addr)
    sock.settimeout(0.3)
    try:  # the acknowledgements
        while True:
            sock.recvfrom(65535)
    except socket.timeout:
        pass
    sock.settimeout(10.0)
    start = time.perf_counter()
    for k in range(steps):
        sock.sendto(bytes(mav.MAVLink_manual_control_message(OWN_SYSID, 0, 0, 650, 0, 0).pack(encoder)), addr)
        end_ms = 200 * (k + 1)
        deadline = time.perf_counter() + 5.0
        while True:  # wait for the own-ship ATTITUDE at the end of this control period
            if time.perf_counter() > deadline:
                stop(proc)
                raise RuntimeError(f"no ATTITUDE at {end_ms} ms after control step {k}")
            data, _ = sock.recvfrom(65535)
            msgs = decoder.parse_buffer(data) or []
            if any(m.get_type() == "ATTITUDE" and m.get_srcSystem() == OWN_SYSID and m.time_boot_ms >= end_ms
                   for m in msgs):
                break
    rate = steps / (time.perf_counter() - start)
    stop(proc)
    sock.close()
    return rate


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100.0  # utime + stime, in clock ticks of 10 ms


def peak_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def realtime(seconds: float, speed: float, tmp: Path, instance: int) -> dict:
    sock = peer(ports(instance).gcs)
    status = tmp / f"rt-{instance}.json"
    proc = start_sitl(instance, "--speed", str(speed), status=status)
    decoder = mav.MAVLink(None)
    sock.recvfrom(65535)
    sock.settimeout(0.2)
    cpu0, wall0 = cpu_s(proc.pid), time.perf_counter()
    attitude_ms = []
    while time.perf_counter() - wall0 < seconds:
        try:
            data, _ = sock.recvfrom(65535)
        except socket.timeout:
            continue
        for m in decoder.parse_buffer(data) or []:
            if m.get_type() == "ATTITUDE" and m.get_srcSystem() == OWN_SYSID:
                attitude_ms.append(m.time_boot_ms)
    wall = time.perf_counter() - wall0
    cpu = cpu_s(proc.pid) - cpu0
    rss = peak_rss_mib(proc.pid)
    time.sleep(1.1)  # one more status write
    s = json.loads(status.read_text())
    stop(proc)
    sock.close()
    sim_span_s = (attitude_ms[-1] - attitude_ms[0]) / 1000 if len(attitude_ms) > 1 else 0.0
    return {"speed": speed, "pace": sim_span_s / wall if wall else 0.0,
            "attitude_hz_sim": (len(attitude_ms) - 1) / sim_span_s if sim_span_s else 0.0,
            "lag_ms": s["lag_ms"], "cpu_percent": 100 * cpu / wall, "peak_rss_mib": rss}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--realtime-s", type=float, default=60.0)
    p.add_argument("--speeds", type=float, nargs="+", default=[2, 5, 10, 20, 40, 80])
    p.add_argument("--speed-s", type=float, default=5.0, help="wall seconds per speed factor")
    a = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="modpilot-bench-"))
    inproc = in_process_steps_per_s(a.steps)
    wire = lockstep_steps_per_s(a.steps, tmp)
    inproc2 = in_process_steps_per_s(a.steps)  # before and after: the baseline brackets the wire run
    base = (inproc + inproc2) / 2
    print(f"lockstep over the wire: {wire:,.0f} control steps/s; in-process World.step (0.2 s): {base:,.0f}"
          f" steps/s; ratio {wire / base:.2f} (goal >= 0.5)")
    r = realtime(a.realtime_s, 1.0, tmp, BASE_INSTANCE + 1)
    lag = r["lag_ms"]
    print(f"real time, speed 1, {a.realtime_s:g} s: sim/wall pace {r['pace']:.4f}; lag of wall behind sim "
          f"p50 {lag['p50']:.2f} ms, p99 {lag['p99']:.2f} ms, max {lag['max']:.2f} ms (goal p99 < 2 ms); "
          f"CPU {r['cpu_percent']:.1f} % of one core; peak RSS {r['peak_rss_mib']:.0f} MiB; "
          f"ATTITUDE {r['attitude_hz_sim']:.1f} Hz")
    print("| speed K | sim/wall pace / K | ATTITUDE Hz (sim) | lag p99 (ms) | CPU % |")
    print("|---|---|---|---|---|")
    for i, k in enumerate(a.speeds):
        r = realtime(a.speed_s, k, tmp, BASE_INSTANCE + 2 + i)
        print(f"| {k:g} | {r['pace'] / k:.3f} | {r['attitude_hz_sim']:.1f} | {r['lag_ms']['p99']:.2f} | "
              f"{r['cpu_percent']:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
