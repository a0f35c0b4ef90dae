"""Benchmark the companion: decision latency, inference time, CPU and memory (real processes).

    python bench/companion_latency.py [--module DIR] [--seconds 30]

Runs ``modpilot sitl --speed 1`` (default streams) and ``modpilot companion`` on loopback
for ``--seconds``; the companion measures, per decision, the time from the arrival of the
telemetry packet that completed its picture to the MANUAL_CONTROL it sent, and the policy's
inference time alone. Without ``--module`` a 256x256 module is trained for 300 steps first
(the network size is what costs, not what it learned). Goal: median < 2 ms, p99 < 10 ms.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100.0


def peak_rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--module", help="a module folder (default: train a fresh 256x256 one)")
    p.add_argument("--seconds", type=float, default=30.0)
    a = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="modpilot-bench-"))
    module = a.module
    if module is None:
        from modpilot.training.train import TrainConfig, train

        module = str(train(TrainConfig(run_dir=str(tmp / "m"), env_steps=300, learning_starts=100,
                                       buffer_size=2000, checkpoint_every=10**6), progress_bar=False))
    instance = 80
    sitl = subprocess.Popen([sys.executable, "-m", "modpilot", "sitl", "--scenario", "track", "--instance",
                             str(instance)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    summary = tmp / "summary.json"
    comp = subprocess.Popen([sys.executable, "-m", "modpilot", "companion", "--module", module, "--instance",
                             str(instance), "--summary-json", str(summary), "--no-zenoh"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(3.0)  # imports and connection
    cpu0, t0 = cpu_s(comp.pid), time.perf_counter()
    time.sleep(a.seconds)
    cpu = (cpu_s(comp.pid) - cpu0) / (time.perf_counter() - t0)
    rss = peak_rss_mib(comp.pid)
    comp.terminate()
    comp.wait(30)
    sitl.terminate()
    sitl.wait(30)
    s = json.loads(summary.read_text())
    print(f"companion with {module}: {s['decisions']} decisions; decision latency median "
          f"{s['latency_ms']['median']:.2f} ms, p99 {s['latency_ms']['p99']:.2f} ms (goal < 2 / < 10 ms); "
          f"inference alone median {s['inference_ms']['median']:.2f} ms; CPU {100 * cpu:.1f} % of one core; "
          f"peak RSS {rss:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
