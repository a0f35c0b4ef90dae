"""``modpilot monitor``, ``modpilot plot``, ``modpilot export-acmi`` and ``modpilot tlog``: what a person watches
while a vehicle flies and looks at afterwards. (Registered by ``modpilot.cli``.)"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

from rich.console import Console


def add_parsers(sub) -> None:
    mon = sub.add_parser(
        "monitor", help="live ground-station view of SITL + companion (MAVLink + zenoh)",
        description="Listen like a ground station: the vehicle's MAVLink ground-station stream (udp "
        "127.0.0.1:14550 + 20 per instance) and the companions' zenoh status and events "
        "(tcp/127.0.0.1:7447 + 20 per instance). Shows link health, both aircraft, the geometry (D, AA, "
        "HCA), the active module, the mission phase and the events; keeps running when a source goes "
        "away. Only one program can listen on a UDP port: beside MAVProxy or QGroundControl, let "
        "MAVProxy fan the stream out (mavproxy.py --master udp:127.0.0.1:14550 --out udp:127.0.0.1:14551 "
        "--out udp:127.0.0.1:14552) and run `modpilot monitor --listen 127.0.0.1:14551`.")
    mon.add_argument("--instance", type=int, nargs="+", default=[0], metavar="N",
                     help="vehicle instance(s) to watch (default: 0)")
    mon.add_argument("--listen", metavar="HOST:PORT",
                     help="listen for MAVLink here instead of 127.0.0.1:14550 + 20 N (one instance)")
    mon.add_argument("--no-zenoh", action="store_true", help="MAVLink only")
    mon.add_argument("--zenoh-connect", nargs="+", default=[], metavar="ENDPOINT",
                     help="more zenoh endpoints to reach (a router, another host), e.g. tcp/10.0.0.5:7447; "
                     "every companion found there is shown")
    mon.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (replaces the default)")
    mon.add_argument("--record", metavar="DIR", help="write DIR/monitor.tlog (all MAVLink heard) and "
                     "DIR/events.jsonl (events from zenoh and MAVLink)")
    mon.add_argument("--once", action="store_true", help="listen --wait seconds, print one snapshot, exit "
                     "(exit 1 if a vehicle was not heard)")
    mon.add_argument("--json", action="store_true", help="snapshots as JSON (one line each) instead of the "
                     "dashboard")
    mon.add_argument("--wait", type=float, default=3.0, metavar="S", help="--once: seconds to listen (default 3)")
    mon.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: until Ctrl-C)")
    mon.add_argument("--refresh-hz", type=float, default=4.0, help="screen (or JSON line) updates per second")

    plot = sub.add_parser(
        "plot", help="draw a flight: 3-D trajectories + time series (PNG)",
        description="Draw a recorded flight: the 3-D trajectories of UAV and target (UAV coloured by "
        "the active module, as the paper's Figures 16 and 18) and time series of altitude, airspeed, D, "
        "AA, HCA and the four controls. FLIGHT is a tlog (sitl --tlog, monitor --record, MAVProxy), a "
        "flight JSON (eval --save-trajectories, an experiment's trajectory.json, the demo) or a companion "
        "--record file.")
    plot.add_argument("flight", metavar="FLIGHT", help="the flight file (a .tlog, a flight .json, a .jsonl record)")
    plot.add_argument("--out", help="PNG path (default: FLIGHT with .png); an existing file is not overwritten "
                      "without --force")
    plot.add_argument("--title", help="figure title (default: the file name)")
    plot.add_argument("--force", action="store_true", help="overwrite the PNG if it exists")

    demo = sub.add_parser(
        "demo", help="SITL + companion fly Mission 1 -> 2 with the shipped modules; result + plots",
        description="The main job: start the SITL and the companion as two processes talking MAVLink on "
        "loopback (companion status over zenoh), fly approach then track with the modules shipped in "
        "modules/ (type 1: Modules #1 -> #2; type 2: #3 -> #4), show progress, print a summary and write "
        "the tlog, the plot, the Tacview ACMI and summary.json to an output folder. Exit 0 on mission "
        "success, 1 on failure, 2 on an error (a busy port, a stray SITL or companion, a stalled flight: the "
        "reason is printed). Lockstep by default (as fast as the processes go); "
        "--speed 1 flies in real time: watch it with MAVProxy (mavproxy.py --master udp:127.0.0.1:14550) "
        "or QGroundControl (UDP, port 14550).")
    demo.add_argument("--aircraft", default="uav_type1", choices=["uav_type1", "uav_type2"])
    demo.add_argument("--seed", type=int, default=0, help="start-noise seed (default: %(default)s)")
    demo.add_argument("--noise", type=float, default=10.0,
                      help="start-noise scale N of Table 4 (default: %(default)s, the evaluation's)")
    demo.add_argument("--alt-offset-ft", type=float, default=0.0, help="start altitude offset (Experiment 4: 4000)")
    demo.add_argument("--speed", type=float, help="K x real time instead of lockstep (1 = real time)")
    demo.add_argument("--scenario", default="approach+track", help="SITL scenario (default: %(default)s)")
    demo.add_argument("--graph", help="module graph TOML (default: modules/type1.toml or type2.toml)")
    demo.add_argument("--instance", type=int, default=0,
                      help="instance 0..99: ports + 20 x N (default: %(default)s)")
    demo.add_argument("--out", help="output folder (default: ~/modpilot-runs/demo/<date-time>)")
    demo.add_argument("--timeout", type=float, help="wall-clock limit in seconds (default: 900 in lockstep; "
                      "the mission's sim-time limit / SPEED + 5 min with --speed)")
    demo.add_argument("--stall-timeout", type=float, default=20.0, metavar="S",
                      help="end the demo (exit 2) when the flight's sim time has not advanced for S s of wall "
                      "time (default: %(default)s; the companion's own lockstep watchdog, 5 s, usually speaks "
                      "first)")
    demo.add_argument("--link", metavar="FILE|JSON",
                      help="degrade the companion's telemetry as a real link would (modpilot sitl --link: a [link] "
                      "TOML file or its fields as JSON; docs/scenarios.md); the ground station and tlog stay true")
    demo.add_argument("--quiet", action="store_true", help="no live progress, only the summary")

    acmi = sub.add_parser(
        "export-acmi", help="write a flight as a Tacview ACMI 2.2 file",
        description="Write FLIGHT (a tlog, a flight JSON or a companion record) as a Tacview ACMI 2.2 "
        "text file with the UAV (blue) and the target (red), to replay it in Tacview. Its ReferenceTime is "
        "the flight's start (a tlog's first sample); a simulated flight without a clock (eval) has none.")
    acmi.add_argument("flight", metavar="FLIGHT", help="the flight file (a .tlog, a flight .json, a .jsonl record)")
    acmi.add_argument("--out", help="ACMI path (default: FLIGHT with .acmi); an existing file is not overwritten "
                      "without --force")
    acmi.add_argument("--force", action="store_true", help="overwrite the ACMI file if it exists")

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


def cmd_tlog(args: argparse.Namespace, console: Console) -> int:
    from .tlogdump import dump_tlog

    dump_tlog(args.tlog, sys.stdout, types=args.types, as_json=args.json)
    return 0


def cmd_plot(args: argparse.Namespace, console: Console) -> int:
    from .flightplot import plot_flight
    from .records import read_flight

    flight = read_flight(args.flight)
    out = plot_flight(flight, _output(args.flight, ".png", args.out, args.force), title=args.title)
    console.print(f"{len(flight.samples)} samples, {flight.samples[-1]['t_s'] - flight.samples[0]['t_s']:.1f} s "
                  f"-> {out}", highlight=False, markup=False)
    return 0


def cmd_export_acmi(args: argparse.Namespace, console: Console) -> int:
    from .acmi import write_acmi
    from .records import read_flight

    flight = read_flight(args.flight)
    out = write_acmi(flight, _output(args.flight, ".acmi", args.out, args.force))
    console.print(f"{len(flight.samples)} frames -> {out} (open it in Tacview)", highlight=False, markup=False)
    return 0


def cmd_demo(args: argparse.Namespace, console: Console) -> int:
    from .demo import Demo, DemoConfig

    if args.speed is not None and not args.speed > 0:
        raise ValueError(f"--speed {args.speed}: expected > 0")
    if not args.stall_timeout > 0:
        raise ValueError(f"--stall-timeout {args.stall_timeout}: expected > 0 s")
    if args.link:
        from modpilot.sitl.link_spec import load_link

        load_link(args.link)  # a bad link: now, not in the SITL's log
    cfg = DemoConfig(aircraft=args.aircraft, scenario=args.scenario, graph=args.graph, seed=args.seed,
                     noise=args.noise, alt_offset_ft=args.alt_offset_ft, speed=args.speed, instance=args.instance,
                     out=args.out, stall_s=args.stall_timeout, link=args.link)
    if args.timeout is not None:
        cfg.timeout_s = args.timeout
    elif args.speed is not None:  # real time (or K x) takes as long as the flight does
        cfg.timeout_s = max(cfg.timeout_s, cfg.max_sim_s / args.speed + 300.0)
    demo = Demo(cfg, console=console, live=not args.quiet)
    console.print(f"modpilot demo: {cfg.aircraft}, {cfg.scenario}, seed {cfg.seed}, noise N={cfg.noise:g}, "
                  f"altitude offset {cfg.alt_offset_ft:g} ft, "
                  f"{'lockstep' if cfg.speed is None else f'{cfg.speed:g}x real time'}; modules "
                  f"{cfg.graph_path()}; output {demo.out}", highlight=False)
    try:
        summary = demo.run()
    except KeyboardInterrupt:
        console.print(f"interrupted: every process stopped; what was recorded is in {demo.out}", highlight=False)
        return 130
    _print_summary(summary, console)
    return summary["exit_code"]


def _print_summary(s: dict, console: Console) -> None:
    from rich.table import Table

    t = Table(title=f"mission {s['result'].upper()} ({s['termination']})", title_style=(
        "bold green" if s["result"] == "success" else "bold red"), show_header=False)
    t.add_column(style="bold")
    t.add_column()
    t.add_row("modules", " -> ".join(s["modules"] or []))
    t.add_row("time", f"{s['sim_s']:.1f} s of sim time in {s['wall_s']:.1f} s of wall time ({s['mode']}), "
              f"{s['decisions']} decisions")
    for h in s["handovers"]:
        t.add_row("handover", f"{h['from']} -> {h['to']} at {h['t_s']:.1f} s (after {h['steps']} steps)")
    if not s["handovers"]:
        t.add_row("handover", "none")
    f = s["final"]
    if f["D_m"] is not None:
        t.add_row("final geometry", f"D {f['D_m'] / 1000:.2f} km · AA {f['AA_deg']:.0f}° · HCA {f['HCA_deg']:.0f}° · "
                  f"altitude {f['alt_m'] / 0.3048:,.0f} ft")
    for name, path in s["files"].items():
        t.add_row(name, path)
    t.add_row("summary", f"{s['out']}/summary.json")
    console.print(t)


def _listen(text: str | None) -> tuple[str, int | None]:
    if text is None:
        return "127.0.0.1", None
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ValueError(f"--listen {text!r}: expected HOST:PORT, e.g. 127.0.0.1:14551")
    return host, int(port)


def cmd_monitor(args: argparse.Namespace, console: Console) -> int:
    from .dashboard import render
    from .monitor import GroundStation, MonitorConfig

    host, port = _listen(args.listen)
    if args.refresh_hz <= 0:
        raise ValueError(f"--refresh-hz {args.refresh_hz}: expected > 0")
    cfg = MonitorConfig(instances=args.instance, listen_host=host, listen_port=port, zenoh=not args.no_zenoh,
                        zenoh_connect=args.zenoh_connect, zenoh_config=args.zenoh_config, record=args.record)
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


COMMANDS = {"demo": cmd_demo, "monitor": cmd_monitor, "plot": cmd_plot, "export-acmi": cmd_export_acmi,
            "tlog": cmd_tlog}
