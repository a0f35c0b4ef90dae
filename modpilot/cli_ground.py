"""``modpilot monitor``, ``modpilot plot`` and ``modpilot export-acmi``: what a person watches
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
        "127.0.0.1:14550 + 10 per instance) and the companions' zenoh status and events "
        "(tcp/127.0.0.1:7447 + 10 per instance). Shows link health, both aircraft, the geometry (D, AA, "
        "HCA), the active module, the mission phase and the events; keeps running when a source goes "
        "away. Only one program can listen on a UDP port: beside MAVProxy or QGroundControl, let "
        "MAVProxy fan the stream out (mavproxy.py --master udp:127.0.0.1:14550 --out udp:127.0.0.1:14551 "
        "--out udp:127.0.0.1:14552) and run `modpilot monitor --listen 127.0.0.1:14551`.")
    mon.add_argument("--instance", type=int, nargs="+", default=[0], metavar="N",
                     help="vehicle instance(s) to watch (default: 0)")
    mon.add_argument("--listen", metavar="HOST:PORT",
                     help="listen for MAVLink here instead of 127.0.0.1:14550+10N (one instance)")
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
    plot.add_argument("flight", metavar="FLIGHT")
    plot.add_argument("--out", help="PNG path (default: FLIGHT with .png)")
    plot.add_argument("--title", help="figure title (default: the file name)")

    acmi = sub.add_parser(
        "export-acmi", help="write a flight as a Tacview ACMI 2.2 file",
        description="Write FLIGHT (a tlog, a flight JSON or a companion record) as a Tacview ACMI 2.2 "
        "text file with the UAV (blue) and the target (red), to replay it in Tacview.")
    acmi.add_argument("flight", metavar="FLIGHT")
    acmi.add_argument("--out", help="ACMI path (default: FLIGHT with .acmi)")


def _default_out(flight: str, suffix: str, out: str | None) -> Path:
    return Path(out) if out else Path(flight).with_suffix(suffix)


def cmd_plot(args: argparse.Namespace, console: Console) -> int:
    from .flightplot import plot_flight
    from .records import read_flight

    flight = read_flight(args.flight)
    out = plot_flight(flight, _default_out(args.flight, ".png", args.out), title=args.title)
    console.print(f"{len(flight.samples)} samples, {flight.samples[-1]['t_s'] - flight.samples[0]['t_s']:.1f} s "
                  f"-> {out}", highlight=False)
    return 0


def cmd_export_acmi(args: argparse.Namespace, console: Console) -> int:
    from .acmi import write_acmi
    from .records import read_flight

    flight = read_flight(args.flight)
    out = write_acmi(flight, _default_out(args.flight, ".acmi", args.out))
    console.print(f"{len(flight.samples)} frames -> {out} (open it in Tacview)", highlight=False)
    return 0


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


COMMANDS = {"monitor": cmd_monitor, "plot": cmd_plot, "export-acmi": cmd_export_acmi}
