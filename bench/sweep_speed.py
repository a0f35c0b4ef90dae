"""Sweep throughput (runs per hour, smoke profile) with 1 and 2 workers, local and Ray backends,
measured in one run (docs/performance.md).

    python bench/sweep_speed.py --runs 6

Each condition runs the same plan -- experiment 1-1 with RUNS seeds at the smoke profile --
into a fresh folder; Ray uses a private local cluster (127.0.0.1) of WORKERS CPUs, started
before the clock starts (its start-up is printed on its own). Prints runs/hour per condition,
2 workers / 1 worker for each backend (goal >= 1.8), and Ray's overhead over local (goal <= 10 %).
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def measure(backend_name: str, workers: int, runs: int, root: Path) -> tuple[float, float]:
    from modpilot.training.sweep import LocalBackend, Sweep

    out = root / f"{backend_name}-{workers}"
    shutil.rmtree(out, ignore_errors=True)
    sweep = Sweep(["1-1"], seeds=list(range(runs)), profile="smoke", out=out, log=lambda *_: None)
    setup_s = 0.0
    if backend_name == "ray":
        from modpilot.training.ray_backend import RayBackend

        t = time.perf_counter()
        backend = RayBackend(workers=workers, log=lambda *_: None)
        setup_s = time.perf_counter() - t
    else:
        backend = LocalBackend(workers, log=lambda *_: None)
    started = time.perf_counter()
    sweep.run(backend)
    return time.perf_counter() - started, setup_s


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=6, help="runs per condition (seeds of experiment 1-1)")
    a = p.parse_args()
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for backend in ("local", "ray"):
            for workers in (1, 2):
                wall, setup = measure(backend, workers, a.runs, Path(tmp))
                rates[backend, workers] = a.runs / wall * 3600
                print(f"{backend:5s} {workers} worker(s): {a.runs} runs in {wall:6.1f} s = "
                      f"{rates[backend, workers]:6.0f} runs/hour" + (f" (cluster start {setup:.1f} s, not counted)"
                                                                     if setup else ""), flush=True)
    for backend in ("local", "ray"):
        print(f"{backend}: 2 workers / 1 worker = {rates[backend, 2] / rates[backend, 1]:.2f} (goal >= 1.8)")
    for workers in (1, 2):
        overhead = rates["local", workers] / rates["ray", workers] - 1
        print(f"{workers} worker(s): Ray's overhead over local = {overhead:+.1%} (goal <= +10 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
