"""``modpilot monitor``, ``plot``, ``demo``, ``export-acmi`` and ``tlog``: what a person runs and watches
while a vehicle flies, and looks at afterwards. The demo's and the monitor's options fill DemoConfig and
MonitorConfig field by field; the ports in the help come from ``mavlink_defs.identity``."""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from rich.console import Console

from modpilot.companion.runner import CompanionConfig
from modpilot.companion.status import default_endpoint
from modpilot.demo import GRAPHS, DemoConfig
from modpilot.mavlink_defs.identity import PORT_STRIDE, ports
from modpilot.monitor import MonitorConfig

from .common import INSTANCE_RANGE, PORT_SHIFT, config_from

GCS = f"{MonitorConfig.listen_host}:{ports(0).gcs}"  # where instance 0's ground-station stream goes
FANNED = [f"{MonitorConfig.listen_host}:{ports(0).gcs + k}" for k in (1, 2)]  # MAVProxy's --out copies (examples)
REAL_TIME_MARGIN_S = 300.0  # demo --speed: the wall-clock limit is the flight's sim-time limit / SPEED and this


def add_parser(sub) -> None:
    _add_monitor(sub)
    _add_plot(sub)
    _add_demo(sub)
    _add_export_acmi(sub)
    _add_tlog(sub)


def _add_monitor(sub) -> None:
    m = MonitorConfig()
    mon = sub.add_parser(
        "monitor", help="live ground-station view of SITL + companion (MAVLink + zenoh)",
        description="Listen like a ground station: the vehicle's MAVLink ground-station stream (udp "
        f"{GCS} + {PORT_STRIDE} per instance) and the companions' zenoh status and events "
        f"({default_endpoint(0)} + {PORT_STRIDE} per instance). Shows link health, both aircraft, the geometry (D, "
        "AA, HCA), the active module, the mission phase and the events; keeps running when a source goes "
        "away. Only one program can listen on a UDP port: beside MAVProxy or QGroundControl, let "
        f"MAVProxy fan the stream out (mavproxy.py --master udp:{GCS} --out udp:{FANNED[0]} "
        f"--out udp:{FANNED[1]}) and run `modpilot monitor --listen {FANNED[0]}`.")
    mon.add_argument("--instance", dest="instances", type=int, nargs="+", default=m.instances, metavar="N",
                     help=f"vehicle instance(s) to watch (default: {' '.join(map(str, m.instances))})")
    mon.add_argument("--listen", metavar="HOST:PORT",
                     help=f"listen for MAVLink here instead of {GCS} + {PORT_STRIDE} N (one instance)")
    mon.add_argument("--no-zenoh", dest="zenoh", action="store_false", default=m.zenoh,
                     help="MAVLink only (default: zenoh too)")
    mon.add_argument("--zenoh-connect", nargs="+", default=m.zenoh_connect, metavar="ENDPOINT",
                     help="more zenoh endpoints to reach (a router, another host), e.g. tcp/10.0.0.5:"
                     f"{ports(0).zenoh}; every companion found there is shown (default: none)")
    mon.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (replaces the default)")
    mon.add_argument("--record", metavar="DIR", help="write DIR/monitor.tlog (all MAVLink heard) and "
                     "DIR/events.jsonl (events from zenoh and MAVLink)")
    mon.add_argument("--once", action="store_true", help="listen --wait seconds, print one snapshot, exit "
                     "(exit 1 if a vehicle was not heard)")
    mon.add_argument("--json", action="store_true", help="snapshots as JSON (one line each) instead of the "
                     "dashboard")
    mon.add_argument("--wait", type=float, default=3.0, metavar="S",
                     help="--once: seconds to listen (default: %(default)g)")
    mon.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C)")
    mon.add_argument("--refresh-hz", type=float, default=4.0,
                     help="screen (or JSON line) updates per second (default: %(default)g)")
    mon.set_defaults(run=run_monitor)


def _add_plot(sub) -> None:
    plot = sub.add_parser(
        "plot", help="draw a flight: 3-D trajectories + time series (PNG)",
        description="Draw a recorded flight: the 3-D trajectories of UAV and target (UAV coloured by "
        "the active module, as the paper's Figures 16 and 18) and time series of altitude, airspeed, D, "
        "AA, HCA and the four controls. FLIGHT is a tlog (sitl --tlog, monitor --record, MAVProxy), a "
        "flight JSON (eval --save-trajectories, an experiment's trajectory.json, the demo) or a companion "
        "--record file.")
    _flight_file(plot, "PNG", ".png", "the PNG")
    plot.add_argument("--title", help="figure title (default: the file name)")
    plot.set_defaults(run=run_plot)


def _add_demo(sub) -> None:
    d = DemoConfig()
    demo = sub.add_parser(
        "demo", help="SITL + companion fly approach -> track with the shipped modules; result + plots",
        description="The main job: start the SITL and the companion as two processes talking MAVLink on "
        "loopback (companion status over zenoh), fly approach then track with the default graph of the "
        "aircraft (modules/type1.toml, modules/type2.toml: today the guidance law in the vehicle's stabilised "
        "mode, baseline/pursuit-approach-stabilised -> pursuit-track-stabilised, until a learned module beats it; --graph modules/learned/type1.toml flies the "
        "learned tracking module after the law's approach, --graph modules/paper/type1.toml the paper's Modules "
        "#1 -> #2), show progress, print a summary and write the tlog, the plot, the Tacview ACMI and "
        "summary.json to an output folder. The scenario, the graph (its modules and missions) and --link are "
        "checked before anything starts. Exit 0 on mission success, 1 on failure, 2 on an error (a bad input, a "
        "busy port, a stray SITL or companion, a stalled flight: the reason is printed). Lockstep by default "
        "(as fast as the processes go); "
        f"--speed 1 flies in real time: watch it with MAVProxy (mavproxy.py --master udp:{GCS}) "
        f"or QGroundControl (UDP, port {ports(0).gcs}).")
    demo.add_argument("--aircraft", default=d.aircraft, choices=sorted(GRAPHS),
                      help="the own-ship, and the shipped graph it flies (default: %(default)s)")
    demo.add_argument("--seed", type=int, default=d.seed, help="start-noise seed (default: %(default)s)")
    demo.add_argument("--noise", type=float, default=d.noise,
                      help="start-noise scale N of Table 4 (default: %(default)s, the evaluation's)")
    demo.add_argument("--alt-offset-ft", type=float, default=d.alt_offset_ft,
                      help="start altitude offset (Experiment 4: 4000)")
    demo.add_argument("--speed", type=float, default=d.speed, help="K x real time instead of lockstep (1 = real time)")
    demo.add_argument("--scenario", default=d.scenario, help="SITL scenario: a shipped name or a .toml path, "
                      "as `modpilot sitl --scenario` (default: %(default)s)")
    demo.add_argument("--graph", default=d.graph, help="module graph TOML, a path or a shipped one "
                      "(modules/paper/type1.toml) (default: modules/type1.toml or type2.toml, by --aircraft)")
    demo.add_argument("--instance", type=int, default=d.instance,
                      help=f"instance {INSTANCE_RANGE}: ports + {PORT_SHIFT} (default: %(default)s)")
    demo.add_argument("--out", default=d.out, help="output folder (default: ~/modpilot-runs/demo/<date-time>)")
    demo.add_argument("--timeout", type=float, help=f"wall-clock limit in seconds (default: {d.timeout_s:g} in "
                      f"lockstep; the mission's sim-time limit / SPEED + {REAL_TIME_MARGIN_S / 60:g} min with --speed)")
    demo.add_argument("--stall-timeout", dest="stall_s", type=float, default=d.stall_s, metavar="S",
                      help="end the demo (exit 2) when the flight's sim time has not advanced for S s of wall "
                      "time (default: %(default)s; the companion's own lockstep watchdog, "
                      f"{CompanionConfig.stall_s:g} s, usually speaks first)")
    demo.add_argument("--link", metavar="NAME|FILE|JSON", default=d.link,
                      help="degrade the companion's telemetry as a real link would (modpilot sitl --link: a shipped "
                      "family by name -- gentle, degraded -- a [link] TOML file or its fields as JSON; "
                      "docs/scenarios.md); the ground station and tlog stay true")
    demo.add_argument("--plan", metavar="FILE", default=d.plan,
                      help="fly a mission plan instead (QGC WPL 110, as QGroundControl and MAVProxy's `wp save` "
                      "write it; modules/plans/demo.waypoints: two waypoints, follow the target, return): the "
                      "companion uploads it, starts it and flies each item with the plan graph's module (goto -> "
                      "goto -> pursuit-approach -> pursuit-track -> return); the plot marks each item reached")
    demo.add_argument("--plan-graph", metavar="FILE", default=d.plan_graph,
                      help="--plan: the module of each item kind (default: modules/type1-plan.toml or "
                      "type2-plan.toml, by --aircraft)")
    demo.add_argument("--quiet", action="store_true", help="no live progress, only the summary")
    demo.set_defaults(run=run_demo)


def _add_export_acmi(sub) -> None:
    acmi = sub.add_parser(
        "export-acmi", help="write a flight as a Tacview ACMI 2.2 file",
        description="Write FLIGHT (a tlog, a flight JSON or a companion record) as a Tacview ACMI 2.2 "
        "text file with the UAV (blue) and the target (red), to replay it in Tacview. Its ReferenceTime is "
        "the flight's start (a tlog's first sample); a simulated flight without a clock (eval) has none.")
    _flight_file(acmi, "ACMI", ".acmi", "the ACMI file")
    acmi.set_defaults(run=run_export_acmi)


def _add_tlog(sub) -> None:
    tlog = sub.add_parser(
        "tlog", help="print a tlog's messages, decoded with modpilot's MAVLink dialect",
        description="Print the messages of a tlog (sitl --tlog, monitor --record, MAVProxy) one per line, as "
        "mavlogdump.py does, but decoded with modpilot's dialect (mavlink_defs/modpilot.xml): plain mavlogdump.py "
        "shows our messages (MODPILOT_MODULE_STATUS, id 45100) as UNKNOWN_45100.")
    tlog.add_argument("tlog", metavar="TLOG", help="the .tlog file")
    tlog.add_argument("--types", nargs="+", metavar="TYPE",
                      help="only these message types, e.g. MODPILOT_MODULE_STATUS STATUSTEXT (default: all)")
    tlog.add_argument("--json", action="store_true", help="one JSON object per line (timestamp, type, sysid, "
                      "compid and the fields)")
    tlog.set_defaults(run=run_tlog)


def _flight_file(parser: argparse.ArgumentParser, what: str, suffix: str, the_file: str) -> None:
    """FLIGHT, --out and --force: what a picture or an export of a flight file takes (``_output``)."""
    parser.add_argument("flight", metavar="FLIGHT", help="the flight file (a .tlog, a flight .json, a .jsonl record)")
    parser.add_argument("--out", help=f"{what} path (default: FLIGHT with {suffix}); an existing file is not "
                        "overwritten without --force")
    parser.add_argument("--force", action="store_true", help=f"overwrite {the_file} if it exists")


def _output(flight: str, suffix: str, out: str | None, force: bool) -> Path:
    """Where a picture or an export of ``flight`` goes: --out, or FLIGHT with ``suffix``; never over
    an existing file without --force, never over the flight itself."""
    path = Path(out).expanduser() if out else Path(flight).with_suffix(suffix)
    if path.exists() and path.resolve() == Path(flight).resolve():
        raise ValueError(f"--out {path} is the flight file itself: choose another path")
    if path.exists() and not force:
        raise ValueError(f"{path} exists: not overwritten (pass --force to overwrite it, or --out to write "
                         "another file)")
    return path


def run_tlog(args: argparse.Namespace, console: Console) -> int:
    from modpilot.tlogdump import dump_tlog

    dump_tlog(args.tlog, sys.stdout, types=args.types, as_json=args.json)
    return 0


def run_plot(args: argparse.Namespace, console: Console) -> int:
    from modpilot.flightplot import plot_flight
    from modpilot.records import read_flight

    flight = read_flight(args.flight)
    out = plot_flight(flight, _output(args.flight, ".png", args.out, args.force), title=args.title)
    console.print(f"{len(flight.samples)} samples, {flight.samples[-1]['t_s'] - flight.samples[0]['t_s']:.1f} s "
                  f"-> {out}", highlight=False, markup=False)
    return 0


def run_export_acmi(args: argparse.Namespace, console: Console) -> int:
    from modpilot.acmi import write_acmi
    from modpilot.records import read_flight

    flight = read_flight(args.flight)
    out = write_acmi(flight, _output(args.flight, ".acmi", args.out, args.force))
    console.print(f"{len(flight.samples)} frames -> {out} (open it in Tacview)", highlight=False, markup=False)
    return 0


def run_demo(args: argparse.Namespace, console: Console) -> int:
    from modpilot.demo import Demo
    from modpilot.progress import INTERRUPTED_EXIT

    if args.speed is not None and not args.speed > 0:
        raise ValueError(f"--speed {args.speed}: expected > 0")
    if not args.stall_s > 0:
        raise ValueError(f"--stall-timeout {args.stall_s}: expected > 0 s")
    cfg = config_from(DemoConfig, args)
    if args.timeout is not None:
        cfg.timeout_s = args.timeout
    elif args.speed is not None:  # real time (or K x) takes as long as the flight does
        cfg.timeout_s = max(cfg.timeout_s, cfg.max_sim_s / args.speed + REAL_TIME_MARGIN_S)
    demo = Demo(cfg, console=console, live=not args.quiet)
    graph = demo.check()  # a bad scenario, graph, mission or link: now, before any process or folder
    demo.check_ports_free()  # a busy port too: the output folder named below is then made
    console.print(f"modpilot demo: {cfg.aircraft}, {cfg.scenario}, seed {cfg.seed}, noise N={cfg.noise:g}, "
                  f"altitude offset {cfg.alt_offset_ft:g} ft, "
                  f"{'lockstep' if cfg.speed is None else f'{cfg.speed:g}x real time'}; "
                  f"{f'plan {cfg.plan}, ' if cfg.plan else ''}modules {graph}; output {demo.out}", highlight=False)
    try:
        summary = demo.run()
    except KeyboardInterrupt:
        console.print(f"interrupted: every process stopped; what was recorded is in {demo.out}", highlight=False)
        return INTERRUPTED_EXIT
    _print_summary(summary, console)
    return summary["exit_code"]


def _print_summary(s: dict, console: Console) -> None:
    from rich.table import Table

    t = Table(title=f"mission {s['result'].upper()} ({s['termination']})", title_style=(
        "bold green" if s["result"] == "success" else "bold red"), show_header=False)
    t.add_column(style="bold")
    t.add_column()
    plan = s.get("plan")
    t.add_row("modules", " -> ".join(plan["modules_flown"] if plan else s["modules"] or []))
    if plan:
        t.add_row("plan", f"{plan['file']}: {len(plan['items'] or [])} items ({', '.join(plan['items'] or [])})")
        for r in plan["reached"]:
            t.add_row("reached", f"item {r['seq']} ({r['kind']}) at {r['t_s']:.1f} s")
    t.add_row("time", f"{s['sim_s']:.1f} s of sim time in {s['wall_s']:.1f} s of wall time ({s['mode']}), "
              f"{s['decisions']} decisions")
    for h in s["handovers"]:
        t.add_row("handover", f"{h['from']} -> {h['to']} at {h['t_s']:.1f} s (after {h['steps']} steps)")
    if not s["handovers"]:
        t.add_row("handover", "none")
    f = s["final"]
    if f["D_m"] is not None and not plan:  # a plan's last item flies to a point, not to the target
        t.add_row("final geometry", f"D {f['D_m'] / 1000:.2f} km · AA {f['AA_deg']:.0f}° · HCA {f['HCA_deg']:.0f}° · "
                  f"altitude {f['alt_m'] / 0.3048:,.0f} ft")
    for name, path in s["files"].items():
        t.add_row(name, path)
    t.add_row("summary", f"{s['out']}/summary.json")
    console.print(t)


def _listen(text: str | None) -> tuple[str, int | None]:
    if text is None:
        return MonitorConfig.listen_host, None
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ValueError(f"--listen {text!r}: expected HOST:PORT, e.g. {FANNED[0]}")
    return host, int(port)


def run_monitor(args: argparse.Namespace, console: Console) -> int:
    from modpilot.dashboard import render
    from modpilot.monitor import GroundStation

    host, port = _listen(args.listen)
    if args.refresh_hz <= 0:
        raise ValueError(f"--refresh-hz {args.refresh_hz}: expected > 0")
    cfg = config_from(MonitorConfig, args, listen_host=host, listen_port=port)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    with GroundStation(cfg) as gs:
        if args.once:
            gs.run_for(args.wait)
            snap = gs.snapshot()
            if args.json:
                print(json.dumps(snap))
            else:
                console.print(render(snap))
            heard = [v for v in snap["vehicles"] if v.get("mavlink") and v["mavlink"]["received"]]
            return 0 if len(heard) == len(cfg.instances) else 1
        deadline = time.monotonic() + args.duration if args.duration else None
        period = 1.0 / args.refresh_hz
        try:
            if args.json:
                while not stop and (deadline is None or time.monotonic() < deadline):
                    gs.run_for(period)
                    sys.stdout.write(json.dumps(gs.snapshot()) + "\n")
                    sys.stdout.flush()
            else:
                from rich.live import Live

                with Live(render(gs.snapshot()), console=console, refresh_per_second=args.refresh_hz,
                          screen=False) as live:
                    while not stop and (deadline is None or time.monotonic() < deadline):
                        gs.run_for(period)
                        live.update(render(gs.snapshot()))
        except KeyboardInterrupt:
            pass
    return 0

