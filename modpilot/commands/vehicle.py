"""``modpilot sitl`` and ``modpilot companion``: the simulated vehicle and the pilot on board, each a
process speaking MAVLink. Their options fill VehicleConfig and CompanionConfig field by field (the
defaults are the configs' own); the ports in the help come from ``mavlink_defs.identity``."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console

from modpilot.companion.runner import CompanionConfig
from modpilot.companion.status import default_endpoint
from modpilot.mavlink_defs.flight_modes import AUTO, FLIGHT_MODE_NAMES
from modpilot.mavlink_defs.identity import COMPANION_COMPID, OWN_SYSID, RUN_ID_MAX, TARGET_SYSID, ports
from modpilot.mavlink_defs.udp import LOOPBACK
from modpilot.sitl import available_scenarios
from modpilot.sitl.vehicle import VehicleConfig

from .common import INSTANCE_RANGE, PER_INSTANCE, PORT_SHIFT, config_from

INSTANCE0 = ports(0)  # the ports of instance 0; instance N's follow (PER_INSTANCE)


def add_parser(sub) -> None:
    _add_sitl(sub)
    _add_companion(sub)


def _add_sitl(sub) -> None:
    d = VehicleConfig()
    v = sub.add_parser("sitl", help="run the SITL vehicle: the simulated world over MAVLink",
                       description=f"Run the simulated world as a MAVLink vehicle: own-ship sysid {OWN_SYSID}, target "
                       f"sysid {TARGET_SYSID} (also as ADSB traffic); ground-station stream to udp "
                       f"{d.peer_host}:{INSTANCE0.gcs}, companion stream to {d.peer_host}:{INSTANCE0.companion} "
                       f"({PER_INSTANCE}); MANUAL_CONTROL in from sysid {d.control_sysid} compid {d.control_compid}. "
                       "It prints a line when the failsafe takes over (no MANUAL_CONTROL for --failsafe-timeout: the "
                       "companion stopped, or none has commanded yet; the vehicle flies on wings level) and when it "
                       "hands back. Ctrl-C stops it.")
    v.add_argument("--aircraft", default=d.aircraft,
                   help="the own-ship: uav_type1, uav_type2 or any JSBSim model (`modpilot aircraft` lists them; "
                   "default: %(default)s)")
    v.add_argument("--scenario", default=d.scenario,
                   help=f"a shipped scenario ({', '.join(available_scenarios())}) or a .toml path "
                   "(docs/scenarios.md; default: %(default)s)")
    v.add_argument("--seed", type=int, default=d.seed,
                   help="draws the scenario's ranges and the start noise (default: %(default)s)")
    v.add_argument("--noise", dest="noise_scale", metavar="NOISE", type=float, default=d.noise_scale,
                   help="start-noise scale N of Table 4 (default: %(default)s)")
    v.add_argument("--alt-offset-ft", type=float, default=d.alt_offset_ft,
                   help="start the own-ship this many feet above (+) or below (-) the scenario's altitude "
                   "(default: %(default)s)")
    mode = v.add_mutually_exclusive_group()
    mode.add_argument("--speed", type=float, default=d.speed, help=f"K x real time (default: {d.speed:g})")
    mode.add_argument("--lockstep", action="store_true", default=d.lockstep,
                      help=f"advance one control period ({d.control_period_s:g} s) per MANUAL_CONTROL received")
    v.add_argument("--instance", type=int, default=d.instance,
                   help=f"instance {INSTANCE_RANGE}: every port + {PORT_SHIFT} (mavlink_defs.identity.ports; "
                   "default: %(default)s)")
    v.add_argument("--bind", dest="bind_host", metavar="BIND", default=d.bind_host,
                   help="address the SITL's sockets bind to (default: %(default)s)")
    v.add_argument("--peer", dest="peer_host", metavar="PEER", default=d.peer_host,
                   help="address the streams are sent to (default: %(default)s)")
    v.add_argument("--failsafe-timeout", dest="failsafe_timeout_s", metavar="FAILSAFE_TIMEOUT", type=float,
                   default=d.failsafe_timeout_s,
                   help="sim seconds without MANUAL_CONTROL before the failsafe flies (default: %(default)s)")
    v.add_argument("--signing-key", dest="signing_key_file", metavar="FILE",
                   help="32-byte key: control and commands must be signed")
    v.add_argument("--tlog", metavar="PATH", help="write a .tlog of everything sent and received")
    v.add_argument("--status-file", metavar="PATH", help="keep a JSON status (counters, timing) here")
    v.add_argument("--max-sim-s", type=float, default=d.max_sim_s, help="stop after this much sim time")
    v.add_argument("--run-id", type=int, default=d.run_id, metavar="N",
                   help=f"report run id N (1..{RUN_ID_MAX}) as the read-only parameter MP_RUN_ID, so a launcher's "
                   "companion can tell its own vehicle from a stray one")
    v.add_argument("--modes", nargs="+", choices=FLIGHT_MODE_NAMES + (AUTO,), metavar="MODE",
                   help=f"the modes it flies, of {', '.join(FLIGHT_MODE_NAMES + (AUTO,))} (manual among them: it "
                   "starts in it; auto: its uploaded plan, flown through the stabilised loops); others are DENIED "
                   "to MAV_CMD_DO_SET_MODE (default: every mode the aircraft has: stabilised and auto where it has "
                   "an aircraft/<name>/stabilised.toml)")
    v.add_argument("--link", metavar="NAME|FILE|JSON", default=d.link,
                   help="degrade the companion stream (only: the ground-station stream stays true) as a real link "
                   "would: a shipped family by name (gentle, degraded: training/links/), a TOML file with a [link] "
                   "table or its fields as JSON, e.g. '{\"own_delay_s\": 0.4, "
                   "\"target_delay_s\": 1.0, \"target_report_hz\": 1}' (docs/scenarios.md: the link); ranges "
                   "are drawn from --seed")
    v.set_defaults(run=run_sitl)


def run_sitl(args: argparse.Namespace, console: Console) -> int:
    from modpilot.sitl.vehicle import Vehicle

    cfg = config_from(VehicleConfig, args, modes=tuple(args.modes) if args.modes else None)
    # a line when the failsafe takes over or hands back (e.g. the companion exited: the vehicle flies on)
    vehicle = Vehicle(cfg, report=lambda text: console.print(text, highlight=False, markup=False))
    # (PortInUse, an OSError, when a port is taken: main() prints one line, exit 2)
    to = {link.name: link.peer[1] for link in vehicle.links}
    degraded = "" if vehicle.link_model is None else f" (degraded: {describe_link(vehicle.link_model)})"
    console.print(f"modpilot SITL: {cfg.aircraft} · {cfg.scenario} · "
                  f"{'lockstep' if cfg.lockstep else f'{cfg.speed:g}x real time'} · GCS stream -> "
                  f"{cfg.peer_host}:{to['gcs']} · companion stream -> {cfg.peer_host}:{to['companion']}"
                  f"{degraded}", highlight=False)
    vehicle.run()
    s = vehicle.status()
    console.print(f"stopped at sim time {s['sim_time_s']:.1f} s after {s['wall_s']:.1f} s; "
                  f"MANUAL_CONTROL accepted: {s['manual_control']}", highlight=False)
    return 0


def describe_link(model) -> str:
    """One line of a flight's link: its delays, report rate, dropouts and noise."""
    noise = model.noise
    parts = [f"own {model.own_delay_s:.2f} s late", f"target {model.target_delay_s:.2f} s late",
             f"target reports {'every sample' if not model.target_report_hz else f'{model.target_report_hz:.2f} Hz'}"]
    if model.dropouts_per_min or model.target_dropouts_per_min:
        parts.append(f"dropouts {model.dropouts_per_min:.2f}/min (target {model.target_dropouts_per_min:.2f}/min) "
                     f"of {model.dropout_s[0]:g}-{model.dropout_s[1]:g} s")
    if not noise.silent:
        parts.append(f"noise {noise.position_noise_m:.1f} m own, {noise.target_position_noise_m:.0f} m target "
                     "(1 sigma)")
    return ", ".join(parts)


def _add_companion(sub) -> None:
    d = CompanionConfig()
    m = sub.add_parser("companion", help="fly the SITL (or a vehicle) with modular policies over MAVLink",
                       description="The on-board companion: reads the vehicle's and the target's telemetry on "
                       f"udp {LOOPBACK}:{INSTANCE0.companion} ({PER_INSTANCE}), flies the modules in order (each hands "
                       "over at its mission's success condition), sends MANUAL_CONTROL as sysid "
                       f"{OWN_SYSID} compid {COMPANION_COMPID}, and reports mission status over zenoh "
                       f"({default_endpoint(0)}; {PER_INSTANCE}). Without "
                       "--graph or --module it flies the shipped graph of the aircraft the vehicle reports (its "
                       "MP_AIRCRAFT parameter: modules/type1.toml for uav_type1, type2.toml for uav_type2). It says "
                       "as they happen the address it waits for the vehicle on, the vehicle and the modules it flies, "
                       "each handover and the mission's end (a line each, with the sim time). Exits 0 "
                       "when the last module's mission succeeds, 1 when the mission fails, 2 on an error (a busy port, "
                       "no vehicle, a refused vehicle, a stalled lockstep flight), with the reason.")
    src = m.add_mutually_exclusive_group()
    src.add_argument("--module", nargs="+", metavar="DIR", help="module folders, flown in this order")
    src.add_argument("--graph", metavar="FILE", help="a module graph TOML ([[modules]] name, path, mission) "
                     "(default: the shipped graph of the vehicle's aircraft)")
    src.add_argument("--plan", metavar="FILE",
                   help="a mission plan (QGC WPL 110, as QGroundControl and MAVProxy's `wp save` write it): "
                   "uploaded to the vehicle, started (MAV_CMD_MISSION_START: AUTO) and flown item by item with the "
                   "plan graph's modules. Without it and without --graph / --module, a plan the vehicle already "
                   "flies in AUTO is flown the same way")
    m.add_argument("--plan-graph", metavar="FILE",
                   help="the plan graph: the module of each item kind ([items.waypoint], [items.loiter], "
                   "[items.return]) and the follow's module graph (default: the shipped one of the vehicle's "
                   "aircraft, modules/type1-plan.toml for uav_type1)")
    m.add_argument("--instance", type=int, default=d.instance,
                   help=f"the SITL instance to fly, {INSTANCE_RANGE}: its ports + {PORT_SHIFT} "
                   "(default: %(default)s)")
    m.add_argument("--vehicle", help="vehicle name in the zenoh keys (default: uav<instance>)")
    m.add_argument("--lockstep", action="store_true", default=d.lockstep,
                   help="the SITL runs --lockstep: one command per decision")
    m.add_argument("--signing-key", dest="signing_key_file", metavar="FILE", help="the SITL's 32-byte signing key")
    m.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (replaces the loopback default)")
    m.add_argument("--no-zenoh", dest="zenoh", action="store_false", default=d.zenoh,
                   help="no status over zenoh (default: status over zenoh)")
    m.add_argument("--connect-timeout", dest="connect_timeout_s", metavar="CONNECT_TIMEOUT", type=float,
                   default=d.connect_timeout_s,
                   help="seconds to wait for the vehicle (default: %(default)s)")
    m.add_argument("--max-decisions", type=int, default=d.max_decisions, help="stop after this many decisions")
    m.add_argument("--record", metavar="FILE", help="write one JSON line per decision (state, stick, positions)")
    m.add_argument("--summary-json", metavar="FILE", help="write the final status snapshot (JSON) here")
    m.add_argument("--zenoh-wait", dest="zenoh_wait_s", type=float, default=d.zenoh_wait_s, metavar="S",
                   help="before flying, wait up to S seconds for a zenoh events subscriber (a monitor) (default: "
                   "%(default)s)")
    m.add_argument("--expect-run-id", type=int, default=d.expect_run_id, metavar="ID",
                   help="fly only a vehicle whose MP_RUN_ID parameter is ID (what `modpilot sitl --run-id ID` "
                   "reports); any other is refused with exit 2")
    m.add_argument("--stall-timeout", dest="stall_s", type=float, default=d.stall_s, metavar="S",
                   help="--lockstep: end the flight (exit 2) when no new telemetry comes for S s (default: "
                   "%(default)s)")
    m.set_defaults(run=run_companion)


def run_companion(args: argparse.Namespace, console: Console) -> int:
    from modpilot.companion.modules import graph_from_folders, load_graph
    from modpilot.companion.runner import Companion, CompanionError
    from modpilot.demo import shipped_graph, shipped_plan_graph

    specs = load_graph(args.graph) if args.graph else graph_from_folders(args.module) if args.module else None
    cfg = config_from(CompanionConfig, args, vehicle=args.vehicle or f"uav{args.instance}")
    # each line as it happens (rich flushes every print: a piped log shows it at once)
    companion = Companion(cfg, specs, graph_for=lambda aircraft: load_graph(shipped_graph(aircraft)),
                          report=lambda text: console.print(text, highlight=False, markup=False),
                          plan_graph_for=shipped_plan_graph)

    def describe(specs) -> str:
        return " -> ".join(f"{s.name} ({s.mission.name})" for s in specs)

    console.print(f"modpilot companion {cfg.vehicle}: "
                  f"{describe(specs) if specs else 'modules of the aircraft the vehicle reports'}"
                  f" · udp {companion.link.port}", highlight=False)

    def summary() -> dict:
        snap = companion.snapshot()
        if args.summary_json:
            Path(args.summary_json).write_text(json.dumps({**snap, "events": companion.events}, indent=2))
        return snap

    try:
        code = companion.run()
    except (CompanionError, TimeoutError):  # the reason is printed by main(), exit 2
        summary()
        raise
    if specs is None and companion.pilot is not None and not hasattr(companion.pilot, "entries"):
        console.print(f"flew {companion.aircraft}'s shipped modules: {describe(companion.pilot.specs)}",
                      highlight=False)
    snap = summary()
    console.print(f"mission {snap['phase']} ({snap['termination']}) after {snap['decisions']} decisions, "
                  f"{snap['handovers']} handover(s); decision latency median {ms(snap['latency_ms']['median'])}",
                  highlight=False)
    return code


def ms(value: float | None) -> str:
    """A latency for people: '1.23 ms' (or 'n/a' before the first decision)."""
    return "n/a" if value is None else f"{value:.2f} ms"
