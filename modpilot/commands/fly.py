"""``modpilot aircraft`` and ``modpilot fly``: the aircraft there are, and a scenario flown with the
stick neutral (the simulated world alone, no MAVLink)."""
from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict

from rich.console import Console
from rich.table import Table

from modpilot.aircraft import AIRCRAFT_DIR
from modpilot.companion.geometry import relative_geometry
from modpilot.sitl import Controls, World, available_aircraft, available_scenarios
from modpilot.sitl.state import M_TO_FT

OWN_AIRCRAFT = ["uav_type1", "uav_type2"]  # the UAVs of aircraft/: what --report flight-tests by default
FIGURES = [  # aircraft/README.md's table: (label, AircraftFigures field, format)
    ("weight (lb)", "weight_lbs", "{:,.0f}"), ("span (ft)", "span_ft", "{:.1f}"),
    ("wing area (ft²)", "wing_area_ft2", "{:.0f}"), ("engines", "engines", "{}"),
    ("static thrust, all engines (lbf)", "static_thrust_lbf", "{:,.0f}"),
    ("thrust-to-weight", "thrust_to_weight", "{:.2f}"),
    ("roll inertia Ixx (slug·ft²)", "ixx_slug_ft2", "{:,.0f}"),
    ("trim throttle at 25,000 ft, 500 ft/s", "trim_throttle", "{:.3f}"),
    ("trim angle of attack (deg)", "trim_alpha_deg", "{:.2f}"),
    ("roll rate at full stick (deg/s)", "roll_rate_dps", "{:.1f}"),
    ("climb rate at full throttle, 500 ft/s (ft/min)", "climb_rate_fpm", "{:,.0f}"),
    ("60 s hands-off: altitude excursion (ft)", "hold_alt_ft", "{:.1f}"),
    ("60 s hands-off: heading excursion (deg)", "hold_hdg_deg", "{:.4f}"),
]


def add_parser(sub) -> None:
    a = sub.add_parser("aircraft", help="list the aircraft; --report flight-tests them",
                       description="List the aircraft modpilot can fly: its own UAVs "
                       f"({', '.join(OWN_AIRCRAFT)}) and every model the jsbsim package ships.")
    a.add_argument("--report", nargs="*", metavar="NAME",
                   help=f"fly the flight tests on these aircraft (default: {' '.join(OWN_AIRCRAFT)}) "
                   "and print their figures as a Markdown table")
    a.add_argument("--json", action="store_true", help="print JSON instead of a table")
    a.set_defaults(run=run_aircraft)

    f = sub.add_parser("fly", help="fly a scenario with neutral stick and trim throttle",
                       description="Fly a scenario in the simulated world (JSBSim own-ship + "
                       "kinematic target) with the stick neutral and the throttle at trim, "
                       "and print the flight and its geometry to the target.")
    f.add_argument("--aircraft", default=OWN_AIRCRAFT[0], help="aircraft name (default: %(default)s)")
    f.add_argument("--scenario", default="track",
                   help=f"scenario name ({', '.join(available_scenarios())}) or a .toml path "
                   "(default: %(default)s)")
    f.add_argument("--seconds", type=float, default=60.0, help="sim time to fly (default: %(default)s)")
    f.add_argument("--seed", type=int, default=0, help="seed of the start noise (default: %(default)s)")
    f.add_argument("--noise", type=float, default=0.0,
                   help="start-noise scale, the curriculum's N (default: %(default)s = nominal start)")
    f.add_argument("--alt-offset-ft", type=float, default=0.0,
                   help="shift the start altitude, in feet (Experiment 4 uses 4000; default: %(default)s)")
    f.add_argument("--every", type=float, default=10.0, metavar="S",
                   help="print a row every S seconds of sim time (and the last one; default: %(default)s)")
    f.add_argument("--json", action="store_true", help="print the samples as JSON")
    f.set_defaults(run=run_fly)


def run_aircraft(args: argparse.Namespace, console: Console) -> int:
    if args.report is None:
        catalogue = available_aircraft()
        if args.json:
            print(json.dumps({name: str(path) for name, path in catalogue.items()}, indent=2))
            return 0
        table = Table(title="aircraft")
        table.add_column("name")
        table.add_column("source")
        for name, path in catalogue.items():
            table.add_row(name, "modpilot" if path.is_relative_to(AIRCRAFT_DIR) else "jsbsim package")
        console.print(table)
        return 0
    from modpilot.sitl.flight_test import measure  # the flight tests take a few seconds

    figures = [measure(name) for name in args.report or OWN_AIRCRAFT]
    if args.json:
        print(json.dumps([asdict(f) for f in figures], indent=2))
        return 0
    print("| figure | " + " | ".join(f.aircraft for f in figures) + " |")
    print("|---|" + "---|" * len(figures))
    for label, key, fmt in FIGURES:
        print(f"| {label} | " + " | ".join(fmt.format(getattr(f, key)) for f in figures) + " |")
    return 0


def run_fly(args: argparse.Namespace, console: Console) -> int:
    world = World(args.aircraft, args.scenario, seed=args.seed)
    state = world.reset(seed=args.seed, noise_scale=args.noise, alt_offset_m=args.alt_offset_ft / M_TO_FT)
    neutral = Controls(throttle_norm=world.trim.throttle_norm)
    steps = int(round(args.seconds / world.control_period_s))
    every = max(1, int(round(args.every / world.control_period_s)))
    samples = [_sample(state)]
    started = time.perf_counter()
    for i in range(1, steps + 1):
        state = world.step(neutral)
        if i % every == 0 or i == steps:
            samples.append(_sample(state))
    wall_s = time.perf_counter() - started
    if args.json:
        print(json.dumps({"aircraft": args.aircraft, "scenario": world.scenario.name,
                          "trim": asdict(world.trim), "samples": samples,
                          "agent_steps_per_s": steps / wall_s if wall_s else None}, indent=2))
        return 0
    table = Table(title=f"{args.aircraft} · scenario {world.scenario.name} · neutral stick, "
                  f"trim throttle {world.trim.throttle_norm:.3f}")
    columns = {"t_s": "t s", "alt_ft": "alt ft", "tas_fps": "TAS ft/s", "hdg_deg": "hdg °",
               "pitch_deg": "pitch °", "roll_deg": "roll °", "D_km": "D km", "AA_deg": "AA °",
               "HCA_deg": "HCA °"}
    for label in columns.values():
        table.add_column(label, justify="right")
    for s in samples:
        table.add_row(*(f"{s[k]:.2f}" if k == "D_km" else f"{s[k]:.0f}" if k == "alt_ft"
                        else f"{s[k]:.1f}" for k in columns))
    console.print(table)
    console.print(f"{steps} agent steps of {world.control_period_s:.1f} s "
                  f"({world.frames_per_step} JSBSim frames each) in {wall_s:.2f} s wall time: "
                  f"{steps / wall_s:,.0f} agent steps/s")
    return 0


def _sample(state) -> dict[str, float]:
    g = relative_geometry(state.own, state.target)
    own = state.own
    return {
        "t_s": state.time_s, "alt_ft": own.alt_m * M_TO_FT, "tas_fps": own.tas_mps * M_TO_FT,
        "hdg_deg": round(math.degrees(own.psi_rad), 1) % 360.0, "pitch_deg": math.degrees(own.theta_rad),
        "roll_deg": math.degrees(own.phi_rad), "D_km": g.distance_m / 1000.0,
        "AA_deg": math.degrees(g.aspect_angle_rad), "HCA_deg": math.degrees(g.heading_cross_angle_rad),
        "target_hdg_deg": math.degrees(state.target.psi_rad),
    }
