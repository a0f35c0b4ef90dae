"""Benchmark: our world step against raw JSBSim, in one process and one run.

    python bench/sim_speed.py [--aircraft uav_type1] [--chunk 500] [--rounds 40]

Raw: ``FGFDMExec.run()`` for the same number of frames, plus setting the four controls
each agent step, on the same aircraft. Ours: ``World.step`` (own-ship + target + typed
state snapshot) plus ``relative_geometry``. Prints agent steps/s of both, the ratio
ours/raw (goal >= 0.9) and the peak memory of the process.
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("JSBSIM_DEBUG", "0")

import jsbsim  # noqa: E402

from modpilot.companion.geometry import relative_geometry  # noqa: E402
from modpilot.sitl import Controls, World  # noqa: E402
from modpilot.sitl.fdm import JSBSIM_ROOT, resolve_aircraft  # noqa: E402


def make_raw(aircraft: str):
    """Raw JSBSim, trimmed at the same start, and a function that runs ``steps`` agent steps."""
    xml = resolve_aircraft(aircraft)
    fdm = jsbsim.FGFDMExec(str(JSBSIM_ROOT))
    fdm.set_aircraft_path(str(xml.parent))
    fdm.set_engine_path(str(JSBSIM_ROOT / "engine"))
    fdm.load_model(xml.stem, False)
    fdm.set_dt(1.0 / 120)
    fdm["ic/h-sl-ft"], fdm["ic/u-fps"], fdm["ic/lat-geod-deg"], fdm["ic/long-gc-deg"] = 25000, 500, 4.5, 3.5
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["simulation/do_simple_trim"] = 1
    throttle = fdm["fcs/throttle-cmd-norm[0]"]
    run = fdm.run

    def steps_of(n: int, frames: int) -> None:
        for _ in range(n):
            fdm["fcs/aileron-cmd-norm"] = 0.0
            fdm["fcs/elevator-cmd-norm"] = 0.0
            fdm["fcs/rudder-cmd-norm"] = 0.0
            fdm["fcs/throttle-cmd-norm"] = throttle
            for _ in range(frames):
                run()
    return steps_of


def make_ours(aircraft: str):
    world = World(aircraft, "track")
    world.reset(seed=0)
    controls = Controls(throttle_norm=world.trim.throttle_norm)
    step = world.step

    def steps_of(n: int, frames: int) -> None:
        for _ in range(n):
            s = step(controls)
            relative_geometry(s.own, s.target)
    return steps_of, world.frames_per_step


def timed(fn, n: int, frames: int) -> float:
    start = time.perf_counter()
    fn(n, frames)
    return (time.perf_counter() - start) / n


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--aircraft", default="uav_type1")
    p.add_argument("--chunk", type=int, default=500, help="agent steps per timed chunk")
    p.add_argument("--rounds", type=int, default=40, help="alternating rounds (raw, ours) of one chunk each")
    args = p.parse_args()
    ours, frames = make_ours(args.aircraft)
    raw = make_raw(args.aircraft)
    # Alternate short chunks and compare medians, so that a change in the machine's load
    # (the other core, a background job) hits both sides alike.
    raw_s, ours_s, ratios = [], [], []
    for _ in range(args.rounds):
        r = timed(raw, args.chunk, frames)
        o = timed(ours, args.chunk, frames)
        raw_s.append(r)
        ours_s.append(o)
        ratios.append(r / o)
    best_raw, best_ours = 1.0 / statistics.median(raw_s), 1.0 / statistics.median(ours_s)
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"aircraft {args.aircraft}, {frames} JSBSim frames per agent step, "
          f"{args.rounds} rounds x {args.chunk} steps each side")
    print(f"raw JSBSim (run + 4 controls):            {best_raw:10,.0f} agent steps/s "
          f"({best_raw * frames:,.0f} frames/s, median)")
    print(f"ours (World.step + snapshot + geometry):  {best_ours:10,.0f} agent steps/s (median)")
    print(f"ratio ours/raw: {statistics.median(ratios):.3f} median of rounds "
          f"[{min(ratios):.3f} .. {max(ratios):.3f}]   (goal >= 0.9)")
    print(f"peak memory (max RSS): {peak_mib:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
