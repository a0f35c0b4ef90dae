"""``modpilot demo``: the SITL and the companion, as two real processes on loopback, fly
Mission 1 -> Mission 2 with the modules that ship in ``modules/``; the demo watches over
zenoh, prints the result and leaves the flight in a folder (tlog, plot, ACMI, summary).

Order of events: the companion starts first (loading torch takes seconds) and announces
itself with its zenoh liveliness token; then the SITL starts -- in lockstep by default, so
the whole mission runs as fast as the two processes can exchange MAVLink, or at a speed
factor (``--speed 1`` is real time, for someone watching in a ground station on udp 14550).
The companion's exit code is the mission's result. Every child is stopped when the demo
ends, fails or is interrupted.

Before any process starts or the output folder is made, :meth:`Demo.check` reads what the
two processes would refuse -- the scenario (a shipped name, with its did-you-mean, or a file),
the module graph with its modules' contracts and missions, the link -- so a bad one fails at
once with the reason each process would give, and leaves no half-filled run folder.

It checks that the vehicle the companion flies is the one it started: a random run id goes
to the SITL (``--run-id``, its MP_RUN_ID parameter) and to the companion (``--expect-run-id``),
which refuses any other vehicle (a stray SITL). A child that exits 2 (a busy port, a refused
vehicle, a stalled flight) ends the demo with that child's reason (:class:`ChildFailed`, exit
2), and so does a flight whose sim time stops advancing for ``stall_s``.
"""
from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from modpilot.companion.status import LISTEN_HOST, default_endpoint
from modpilot.mavlink_defs.identity import RUN_ID_MAX, check_run_id, ports
from modpilot.mavlink_defs.port_holder import require_free
from modpilot.modules import MODULES_DIR  # the shipped modules, in the checkout or the installed package
from modpilot.sitl.state import M_TO_FT
from modpilot.training.config import DEFAULT_NOISE_SCALE

from .monitor import ZenohWatcher

GRAPHS = {"uav_type1": MODULES_DIR / "type1.toml", "uav_type2": MODULES_DIR / "type2.toml"}


ERROR_EXIT = 2  # what `modpilot` exits with on an error (a child's reason is its last "error:" line)


class DemoError(RuntimeError):
    """The demo could not run (a child failed to start, a missing module graph, a busy port)."""


class ChildFailed(DemoError):
    """The SITL or the companion stopped with an error (exit 2); the message is its reason."""


def shipped_plan_graph(aircraft: str | None) -> Path:
    """The plan graph that ships for ``aircraft`` (``modules/type1-plan.toml`` for uav_type1, ...): what flies a
    mission plan's items (``modpilot companion`` with a plan started, ``modpilot demo --plan``)."""
    graph = shipped_graph(aircraft)
    path = graph.with_name(graph.stem + "-plan.toml")
    if not path.is_file():
        raise NoShippedGraph(f"plan graph {path} not found (expected a TOML of [items.*] name/path and follow)")
    return path


class NoShippedGraph(ValueError):
    """No shipped module graph for an aircraft (or the aircraft is not known)."""


def shipped_graph(aircraft: str | None) -> Path:
    """The module graph that ships for ``aircraft`` (``modules/type1.toml`` for uav_type1, ...):
    what ``modpilot demo`` flies, and ``modpilot companion`` without --graph / --module."""
    path = GRAPHS.get(aircraft)
    if path is None:
        which = f"aircraft {aircraft!r}" if aircraft else "an aircraft without a code (mavlink_defs.identity)"
        raise NoShippedGraph(f"no shipped modules for {which}: expected one of {sorted(GRAPHS)} "
                             "(or --graph FILE / --module DIR)")
    if not path.is_file():
        raise NoShippedGraph(f"module graph {path} not found (expected a TOML of [[modules]] name/path/mission)")
    return path


@dataclass
class DemoConfig:
    aircraft: str = "uav_type1"
    scenario: str = "approach+track"
    graph: str | None = None  # default: the shipped graph of the aircraft
    seed: int = 0
    noise: float = DEFAULT_NOISE_SCALE  # start-noise scale N of Table 4: the evaluation's
    alt_offset_ft: float = 0.0
    speed: float | None = None  # None: lockstep
    instance: int = 0
    out: str | None = None
    max_sim_s: float = 3600.0
    startup_timeout_s: float = 120.0
    timeout_s: float = 900.0  # wall clock for the whole flight
    stall_s: float = 20.0  # the flight's sim time not advancing this long (wall time) ends the demo
    run_id: int | None = None  # given to the SITL and the companion; None: a random one
    link: str | None = None  # the SITL's --link: the companion stream degraded (sitl.link_spec); None: true
    plan: str | None = None  # a mission plan (QGC WPL 110): the companion uploads and flies it (--plan)
    plan_graph: str | None = None  # its plan graph; None: the aircraft's shipped one (modules/type1-plan.toml)

    def graph_path(self) -> Path:
        if not self.graph:
            try:
                return shipped_graph(self.aircraft)
            except NoShippedGraph as exc:
                raise DemoError(str(exc)) from None
        # a file, or a shipped graph by its checkout path or name (modules/paper/type1.toml): load_graph's
        # lookup, which the companion makes too (Demo.check reads it; a missing one is its error)
        return Path(self.graph)


def default_out() -> Path:
    return Path("~/modpilot-runs/demo").expanduser() / time.strftime("%Y%m%d-%H%M%S")


class Demo:
    def __init__(self, cfg: DemoConfig, console=None, live: bool = True):
        self.cfg = cfg
        self.console = console
        self.live = live
        self.out = Path(cfg.out).expanduser() if cfg.out else default_out()
        self.children: list[subprocess.Popen] = []
        self.watcher: ZenohWatcher | None = None
        self.events: list[dict] = []
        self._interrupted = False
        self.run_id = check_run_id(cfg.run_id) if cfg.run_id is not None else random.randint(1, RUN_ID_MAX)

    # ------------------------------------------------------------------ processes
    def _spawn(self, name: str, *args: str) -> subprocess.Popen:
        log = open(self.out / f"{name}.log", "w")
        proc = subprocess.Popen([sys.executable, "-m", "modpilot", *args], stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env={**os.environ, "JSBSIM_DEBUG": "0"},
                                start_new_session=True)  # our Ctrl-C is not theirs: we stop them in order
        log.close()
        self.children.append(proc)
        return proc

    def stop_children(self, grace_s: float = 10.0) -> None:
        for proc in reversed(self.children):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                proc.send_signal(signal.SIGCONT)  # a stopped child (SIGSTOP, Ctrl-Z) handles its SIGTERM now
        deadline = time.monotonic() + grace_s
        for proc in self.children:
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def _on_signal(self, *_):
        self._interrupted = True

    # ------------------------------------------------------------------ the flight
    def check(self) -> Path:
        """The demo's inputs, read as the SITL and the companion will read them: the scenario
        (``sitl.scenario``: an unknown name gets a did-you-mean, a file its field errors), the module
        graph (``companion.modules.load_graph``: each module's contract and the mission it flies) and
        the link (``sitl.link_spec``). Raises their errors (ValueErrors); returns the graph's path.
        Nothing is started and nothing written."""
        from modpilot.companion.modules import load_graph
        from modpilot.sitl.scenario import load_scenario

        load_scenario(self.cfg.scenario)
        from modpilot.companion.modules import check_graph_aircraft

        if self.cfg.plan:  # the plan's file and graph, read as the companion will
            return self._check_plan()

        graph = self.cfg.graph_path()
        load_graph(graph)
        check_graph_aircraft(graph, self.cfg.aircraft)  # a graph made for another aircraft: one line
        if self.cfg.link:
            from modpilot.sitl.link_spec import load_link

            load_link(self.cfg.link)
        return graph

    def _check_plan(self) -> Path:
        from modpilot.companion.modules import check_graph_aircraft
        from modpilot.companion.plan_client import read_waypoints
        from modpilot.companion.plan_pilot import load_plan_graph

        if self.cfg.graph:
            raise DemoError("--plan flies the plan graph's modules: give --plan-graph, not --graph")
        read_waypoints(self.cfg.plan)
        try:
            graph = Path(self.cfg.plan_graph) if self.cfg.plan_graph else shipped_plan_graph(self.cfg.aircraft)
        except NoShippedGraph as exc:
            raise DemoError(str(exc)) from None
        check_graph_aircraft(load_plan_graph(graph).path, self.cfg.aircraft)
        return graph

    def run(self) -> dict:
        from modpilot.companion.plan_client import resolve_plan

        cfg = self.cfg
        graph = self.check()  # before a process starts or the folder is made: a bad input leaves nothing
        self.check_ports_free()
        self.out.mkdir(parents=True, exist_ok=True)
        previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        started = time.monotonic()
        try:
            self.watcher = ZenohWatcher([default_endpoint(cfg.instance)], on_event=self._event)
            inst = str(cfg.instance)
            flies = ["--plan", str(resolve_plan(cfg.plan)), "--plan-graph", str(graph)] if cfg.plan \
                else ["--graph", str(graph)]
            companion = self._spawn(
                "companion", "companion", *flies, "--instance", inst, "--zenoh-wait", "15",
                "--connect-timeout", str(cfg.startup_timeout_s), "--summary-json", str(self.out / "companion.json"),
                "--record", str(self.out / "companion.jsonl"), "--expect-run-id", str(self.run_id),
                *(["--lockstep"] if cfg.speed is None else []))
            self._wait_for_companion(companion)
            mode = ["--lockstep"] if cfg.speed is None else ["--speed", f"{cfg.speed:g}"]
            sitl = self._spawn(
                "sitl", "sitl", "--aircraft", cfg.aircraft, "--scenario", cfg.scenario, "--seed", str(cfg.seed),
                "--noise", f"{cfg.noise:g}", "--alt-offset-ft", f"{cfg.alt_offset_ft:g}", "--instance", inst,
                "--tlog", str(self.out / "flight.tlog"), "--status-file", str(self.out / "sitl-status.json"),
                "--max-sim-s", f"{cfg.max_sim_s:g}", "--run-id", str(self.run_id), *mode,
                *(["--link", cfg.link] if cfg.link else []))
            code = self._fly(companion, sitl, started)
        finally:
            self.stop_children()
            if self.watcher is not None:
                self.watcher.close()
            for s, handler in previous.items():
                signal.signal(s, handler)
        return self._finish(code, time.monotonic() - started)

    def check_ports_free(self) -> None:
        """The companion's ports must be free: a stray companion there would be watched instead of ours."""
        p = ports(self.cfg.instance)
        for proto, port in (("udp", p.companion), ("tcp", p.zenoh)):
            require_free(LISTEN_HOST, port, proto,
                         "the demo's companion needs it (stop that process, or use another --instance)")

    def _child_failed(self, name: str, proc: subprocess.Popen) -> ChildFailed:
        log = self.out / f"{name}.log"
        return ChildFailed(f"the {'SITL' if name == 'sitl' else name} stopped: {_reason(log)} (exit "
                           f"{proc.returncode}; {log})")

    def _event(self, vehicle, source, text, **fields) -> None:
        self.events.append({"wall": time.time(), "source": source, "text": text, **fields})
        if self.console is not None and self.live:
            self.console.print(f"  [dim]{time.strftime('%H:%M:%S')}[/] {text}", highlight=False)

    def _wait_for_companion(self, companion: subprocess.Popen) -> None:
        deadline = time.monotonic() + self.cfg.startup_timeout_s
        vehicle = f"uav{self.cfg.instance}"
        while not self.watcher.view(vehicle, time.monotonic())["alive"]:
            if self._interrupted:
                raise KeyboardInterrupt
            if companion.poll() is not None:
                if companion.returncode == ERROR_EXIT:
                    raise self._child_failed("companion", companion)
                raise DemoError(f"the companion stopped at start (exit {companion.returncode}); see "
                                f"{self.out / 'companion.log'}:\n{_tail(self.out / 'companion.log')}")
            if time.monotonic() > deadline:
                raise DemoError(f"the companion did not come up within {self.cfg.startup_timeout_s:g} s")
            time.sleep(0.1)

    def _fly(self, companion, sitl, started: float) -> int:
        vehicle = f"uav{self.cfg.instance}"
        deadline = time.monotonic() + self.cfg.timeout_s
        progress = None
        if self.console is not None and self.live:
            from rich.live import Live

            progress = Live(console=self.console, refresh_per_second=4, transient=True)
            progress.start()
        progress_sim_s, progress_wall = -1.0, time.monotonic()  # the stall watchdog's last advance
        try:
            while companion.poll() is None:
                if self._interrupted:
                    raise KeyboardInterrupt
                if sitl.poll() is not None and companion.poll() is None:
                    if sitl.returncode == ERROR_EXIT:
                        raise self._child_failed("sitl", sitl)
                    time.sleep(1.0)  # the vehicle ended (max sim time): let the companion report
                    if companion.poll() is None:
                        raise DemoError(f"the SITL stopped (exit {sitl.returncode}) before the mission ended; "
                                        f"see {self.out / 'sitl.log'}:\n{_tail(self.out / 'sitl.log')}")
                now = time.monotonic()
                if now > deadline:
                    raise DemoError(f"the mission took longer than {self.cfg.timeout_s:g} s of wall time")
                status = self.watcher.view(vehicle, now)["status"]
                sim_s = self._sim_s(status)
                if sim_s > progress_sim_s:
                    progress_sim_s, progress_wall = sim_s, now
                elif progress_sim_s > 0 and now - progress_wall > self.cfg.stall_s and companion.poll() is None:
                    raise DemoError(f"the flight stalled: sim time {max(progress_sim_s, 0):.1f} s has not advanced "
                                    f"for {now - progress_wall:.0f} s (neither the companion's status nor the SITL's "
                                    f"says otherwise); see {self.out / 'companion.log'} and {self.out / 'sitl.log'}")
                if progress is not None:
                    progress.update(_progress_line(status, now - started))
                time.sleep(0.25)
        finally:
            if progress is not None:
                progress.stop()
        if companion.returncode == ERROR_EXIT:
            raise self._child_failed("companion", companion)
        return companion.returncode

    def _sim_s(self, status: dict | None) -> float:
        """The latest sim time either side reports: the companion's zenoh status, the SITL's status file."""
        sim_s = (status.get("t_ms") or -1) / 1000.0 if status else -1.0
        try:
            sim_s = max(sim_s, float(json.loads((self.out / "sitl-status.json").read_text())["sim_time_s"]))
        except (OSError, ValueError, KeyError, TypeError):
            pass
        return sim_s

    # ------------------------------------------------------------------ the record
    def _plan_summary(self, companion: dict) -> dict:
        """A plan's flight: its items, the modules each flew (the order they flew in) and when each was reached."""
        events = companion.get("events", [])
        items = next((e.get("items") for e in events if e.get("event") == "started"), None)
        flown = []
        for e in events:
            if e.get("event") == "item":
                flown += e["module"].split(" -> ")
            elif e.get("event") == "handover":
                pass  # the follow's chain is named whole by its item event
        return {"file": str(self.cfg.plan), "items": items, "modules_flown": flown,
                "reached": [{"seq": e["seq"], "kind": e.get("item_kind"), "t_s": e["t_ms"] / 1000.0}
                            for e in events if e.get("event") == "reached"]}

    def _finish(self, code: int, wall_s: float) -> dict:
        from .acmi import write_acmi
        from .flightplot import plot_flight
        from .records import read_flight

        companion = json.loads((self.out / "companion.json").read_text()) if (self.out / "companion.json").exists() \
            else {}
        sitl = json.loads((self.out / "sitl-status.json").read_text()) if (self.out / "sitl-status.json").exists() \
            else {}
        handovers = [e for e in companion.get("events", []) if e.get("event") == "handover"]
        files = {}
        tlog = self.out / "flight.tlog"
        if tlog.exists() and tlog.stat().st_size:
            flight = read_flight(tlog)
            flight.label = f"demo: {self.cfg.aircraft}, seed {self.cfg.seed}, {companion.get('phase', '?')}"
            files["tlog"] = str(tlog)
            files["plot"] = str(plot_flight(flight, self.out / "flight.png"))
            files["acmi"] = str(write_acmi(flight, self.out / "flight.acmi"))
        success = code == 0 and companion.get("phase") == "succeeded"
        summary = {
            "result": "success" if success else "failure", "exit_code": 0 if success else 1,
            "termination": companion.get("termination"), "aircraft": self.cfg.aircraft,
            "scenario": self.cfg.scenario, "seed": self.cfg.seed, "alt_offset_ft": self.cfg.alt_offset_ft,
            "mode": "lockstep" if self.cfg.speed is None else f"{self.cfg.speed:g}x real time",
            "sim_s": (companion.get("t_ms") or 0) / 1000.0, "wall_s": round(wall_s, 1),
            "decisions": companion.get("decisions"),
            "modules": companion.get("events", [{}])[0].get("modules") if companion.get("events") else None,
            "plan": self._plan_summary(companion) if self.cfg.plan else None,
            "handovers": [{"t_s": h["t_ms"] / 1000.0, "from": h.get("from"), "to": h.get("to"),
                           "steps": h.get("steps")} for h in handovers],
            "final": {"D_m": companion.get("D_m"), "AA_deg": companion.get("AA_deg"),
                      "HCA_deg": companion.get("HCA_deg"), "alt_m": companion.get("alt_m")},
            "manual_control_received": sitl.get("manual_control"),
            "link": sitl.get("link"),  # the companion stream's link as drawn (None: the true picture)
            "out": str(self.out), "files": files,
        }
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary


def _progress_line(status: dict | None, wall_s: float):
    from rich.text import Text

    if not status:
        return Text(f"  waiting for the companion's first report ... {wall_s:.0f} s", style="dim")
    d = status.get("D_m")
    alt = status.get("alt_m")
    return Text(f"  {status.get('phase')} · {status.get('active_module')} ({status.get('mission')}) · "
                f"sim {(status.get('t_ms') or 0) / 1000:.0f} s · D {d / 1000:.2f} km · "
                f"AA {_deg(status.get('AA_deg'))} · HCA {_deg(status.get('HCA_deg'))} · "
                f"alt {alt * M_TO_FT:,.0f} ft · wall {wall_s:.0f} s" if d is not None and alt is not None
                else f"  {status.get('phase')} · {status.get('active_module')} · wall {wall_s:.0f} s")


def _deg(v) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.0f}°"


def _reason(log: Path) -> str:
    """A child's reason: the last ``error:`` line of its log (how `modpilot` reports an error), or its tail."""
    lines = _tail(log, 200).splitlines()
    errors = [line for line in lines if line.startswith("error:")]
    if errors:
        return errors[-1].removeprefix("error:").strip()
    return " / ".join(line.strip() for line in lines[-3:] if line.strip()) or "no reason given"


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""
