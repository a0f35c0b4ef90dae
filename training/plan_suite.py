"""``modpilot plan-suite``: random mission plans flown in-process by the plan graph's modules, each item judged
reached by the vehicle's own rules (``sitl.plan``), over the conditions of a plan suite file
(``training/suites/waypoints.toml``).

A flight: the world of the condition's scenario family (``sitl.World``, stabilised loops; the condition's
``link`` family degrading what the pilot sees, as ``modpilot sitl --link`` does), a plan of 3-8 items drawn
from the flight's seed (``random_plan``: waypoints 4-20 km apart and up to 1 km up or down, timed and counted
loiters either way round, speed changes, at most one follow of the target, the return or a waypoint last),
``companion.plan_pilot.PlanPilot`` flying each item as the companion does, and ``sitl.plan.PlanProgress``
judging it as the vehicle does. A follow that ends (success or failure) moves the plan on, as the companion
does over MAVLink; its handovers start the target's next manoeuvre, as the SITL does. The flight ends when
the plan is complete, at a crash (below 100 m, the missions' crash altitude), or at its time limit
(600 s + 400 s per item, 2,700 s per follow: its approach and track missions end it by their own timeouts,
2,000 s and 600 s, first).
"""
from __future__ import annotations

import math
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from modpilot.companion.missions import SUCCESS
from modpilot.companion.plan_client import PlanEntry
from modpilot.companion.plan_pilot import IN_MISSION_MODE, PlanPilot, load_plan_graph
from modpilot.mavlink_defs import modpilot as mav
from modpilot.sitl import Controls, World
from modpilot.sitl.link_model import Link
from modpilot.sitl.link_spec import load_link
from modpilot.sitl.plan import PlanItem, PlanProgress
from modpilot.sitl.target import offset_lat_lon_deg

SUITES_DIR = Path(__file__).resolve().parent / "suites"
CRASH_ALTITUDE_M = 100.0
ITEM_S, FOLLOW_S = 400.0, 2700.0  # a flight's time limit: 600 s + this per item (a follow: its chain's missions' own)
ALT_RANGE_M = (2000.0, 11000.0)  # the plan's altitudes (above sea level) stay within this
REL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
KIND_WEIGHTS = {"waypoint": 0.45, "loiter_time": 0.15, "loiter_turns": 0.1, "change_speed": 0.15, "follow": 0.15}


@dataclass(frozen=True)
class PlanCondition:
    name: str
    scenario: str
    link: str | None = None


@dataclass
class PlanSuite:
    name: str
    description: str
    flights: int
    conditions: list[PlanCondition]
    path: Path


def load_plan_suite(name_or_path: str | Path) -> PlanSuite:
    path = Path(name_or_path).expanduser()
    if not path.is_file():
        path = SUITES_DIR / f"{name_or_path}.toml"
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"cannot read plan suite {name_or_path}: {exc}") from exc
    if data.get("kind") != "plans" or not data.get("conditions"):
        raise ValueError(f"{path}: expected kind = \"plans\" and [[conditions]] (name, scenario, link)")
    conditions = []
    for i, c in enumerate(data["conditions"]):
        unknown = sorted(set(c) - {"name", "scenario", "link"})
        if unknown or "name" not in c or "scenario" not in c:
            raise ValueError(f"{path}: conditions[{i}]: expected name, scenario and an optional link (got "
                             f"{sorted(c)})")
        conditions.append(PlanCondition(c["name"], c["scenario"], c.get("link")))
    return PlanSuite(data.get("name", path.stem), data.get("description", ""), int(data.get("flights", 20)),
                     conditions, path)


def _e7(deg: float) -> int:
    return int(round(deg * 1e7))


def random_plan(rng: np.random.Generator, home: tuple[float, float, float]) -> list[PlanEntry]:
    """A plan of 3-8 items from ``rng`` (see the module's docstring), positions from ``home``."""
    n = int(rng.integers(3, 9))
    kinds = list(KIND_WEIGHTS)
    weights = np.array(list(KIND_WEIGHTS.values()))
    lat, lon, alt = home
    entries: list[PlanEntry] = []
    followed = False
    for seq in range(n):
        last = seq == n - 1
        if last:
            kind = "return" if rng.random() < 0.5 else "waypoint"
        else:
            kind = str(rng.choice(kinds, p=weights / weights.sum()))
        if kind == "follow" and followed:
            kind = "waypoint"
        if kind == "return":
            entries.append(PlanEntry(seq, mav.MAV_FRAME_MISSION, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0))
        elif kind == "follow":
            followed = True
            entries.append(PlanEntry(seq, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_FOLLOW, 2, 0, 0, 0, 0, 0, 0))
        elif kind == "change_speed":
            entries.append(PlanEntry(seq, mav.MAV_FRAME_MISSION, mav.MAV_CMD_DO_CHANGE_SPEED, 0,
                                     float(rng.uniform(120.0, 170.0)), 0, 0, 0, 0, 0))
        else:
            bearing, distance = rng.uniform(0.0, 2 * math.pi), rng.uniform(4000.0, 20000.0)
            lat, lon = offset_lat_lon_deg(lat, lon, 0.0, distance * math.cos(bearing), distance * math.sin(bearing))
            alt = float(np.clip(alt + rng.uniform(-1000.0, 1000.0), *ALT_RANGE_M))
            p1, p3 = 0.0, 0.0
            command = mav.MAV_CMD_NAV_WAYPOINT
            if kind == "loiter_time":
                command, p1 = mav.MAV_CMD_NAV_LOITER_TIME, float(rng.uniform(20.0, 90.0))
            elif kind == "loiter_turns":
                command, p1 = mav.MAV_CMD_NAV_LOITER_TURNS, float(rng.uniform(0.5, 1.5))
            if command != mav.MAV_CMD_NAV_WAYPOINT:
                p3 = float(rng.choice([-1.0, 1.0]) * rng.uniform(2500.0, 5000.0))
            entries.append(PlanEntry(seq, REL, command, p1, 0, p3, 0, _e7(lat), _e7(lon), alt - home[2]))
    return entries


@dataclass
class PlanFlight:
    condition: str
    aircraft: str
    seed: int
    kinds: list[str]
    reached: list[bool]
    follow: str | None = None  # the follow's end (success, crash, ...) where the plan had one
    crash: bool = False
    complete: bool = False
    sim_s: float = 0.0
    cpu_s: float = 0.0
    lowest_m: float = math.inf
    events: list[dict] = field(default_factory=list)


def fly_plan(aircraft: str, condition: PlanCondition, seed: int, graph_path: str | Path) -> PlanFlight:
    """One random plan flown (see the module's docstring)."""
    started = time.process_time()
    rng = np.random.default_rng(seed)
    world = World(aircraft, condition.scenario, flight_mode="stabilised")
    state = world.reset(seed=seed)
    own = state.own
    home = (own.lat_deg, own.lon_deg, own.alt_m)
    entries = random_plan(rng, home)
    progress = PlanProgress(tuple(PlanItem(e.command, e.frame, e.param1, e.param2, e.param3, e.param4, e.x, e.y, e.z)
                                  for e in entries), home)
    progress.set_active(True)
    pilot = PlanPilot(load_plan_graph(graph_path), entries, home, trim_throttle=world.trim.throttle_norm,
                      aircraft=aircraft)
    link = None
    seen = (state.own, state.target)
    if condition.link:
        model, _ = load_link(condition.link).draw_recorded(rng)
        link = Link(model, rng)
        seen = link.reset(world.time_s, state.own, state.target)
    flight = PlanFlight(condition.name, aircraft, seed, [e.kind for e in entries], [False] * len(entries))
    reached: list[int] = []
    handovers = 0
    limit_s = 600.0 + sum(FOLLOW_S if e.kind == "follow" else ITEM_S for e in entries)
    while world.time_s < limit_s:
        state_now = mav.MISSION_STATE_COMPLETE if progress.complete else mav.MISSION_STATE_ACTIVE
        pilot.update((progress.current, len(entries), state_now, IN_MISSION_MODE), reached)
        if progress.complete:
            flight.complete = True
            break
        stick, events = pilot.decide(seen[0], seen[1], home[0], home[1])
        for e in events:
            if e["event"] in ("follow_done", "item_failed"):
                flight.follow = e["termination"]
                if e["event"] == "follow_done":
                    reached += progress.follow_done()
                else:
                    progress.follow_done()  # the plan moves on; the follow is not counted reached
        for _ in range(pilot.handovers - handovers):
            world.handover()  # the target's next scripted manoeuvre, as the SITL starts it
        handovers = pilot.handovers
        state = world.step(Controls(**stick._asdict()) if stick is not None else Controls(throttle_norm=0.7))
        if link is not None:
            seen = link.observe(world.time_s, state.own, state.target)
        else:
            seen = (state.own, state.target)
        flight.lowest_m = min(flight.lowest_m, state.own.alt_m)
        if state.own.alt_m < CRASH_ALTITUDE_M or not math.isfinite(state.own.alt_m):
            flight.crash = True
            break
        reached += progress.step(world.time_s, state.own.lat_deg, state.own.lon_deg)
    for seq in reached:
        flight.reached[seq] = True
    flight.sim_s, flight.cpu_s = world.time_s, time.process_time() - started
    return flight


def _one(args: tuple) -> dict:
    aircraft, condition, seed, graph = args
    return asdict(fly_plan(aircraft, condition, seed, graph))


def run_plan_suite(suite: PlanSuite, aircraft: list[str], graphs: dict[str, str], flights: int | None = None,
                   seed: int = 60_000, workers: int = 1, progress=None) -> list[dict]:
    """Every flight of ``suite`` for each aircraft (its plan graph from ``graphs``), seeds ``seed`` + k per
    condition; in ``workers`` processes. ``progress(done, total)`` after each flight."""
    n = flights or suite.flights
    jobs = [(a, c, seed + k, graphs[a]) for a in aircraft for c in suite.conditions for k in range(n)]
    out = []
    if workers <= 1:
        for job in jobs:
            out.append(_one(job))
            if progress:
                progress(len(out), len(jobs))
        return out
    import multiprocessing as mp
    import signal

    # the workers leave Ctrl-C to this process (it stops them, one line, no worker's traceback)
    with mp.get_context("spawn").Pool(workers, initializer=signal.signal, initargs=(signal.SIGINT, signal.SIG_IGN)) \
            as pool:
        for row in pool.imap(_one, jobs):
            out.append(row)
            if progress:
                progress(len(out), len(jobs))
    return out


def item_table(rows: list[dict]) -> list[dict]:
    """Per aircraft and item kind: items flown, reached, the share."""
    table: dict[tuple[str, str], list[int]] = {}
    for r in rows:
        for kind, ok in zip(r["kinds"], r["reached"]):
            cell = table.setdefault((r["aircraft"], kind), [0, 0])
            cell[0] += 1
            cell[1] += int(ok)
    return [{"aircraft": a, "kind": k, "items": n, "reached": m, "share": m / n}
            for (a, k), (n, m) in sorted(table.items())]


def condition_table(rows: list[dict]) -> list[dict]:
    """Per aircraft and condition: plans flown, complete (every item reached), crashes, follows held."""
    table: dict[tuple[str, str], dict] = {}
    for r in rows:
        cell = table.setdefault((r["aircraft"], r["condition"]), {"plans": 0, "complete": 0, "crash": 0,
                                                                   "follows": 0, "follows_held": 0, "cpu_s": 0.0})
        cell["plans"] += 1
        cell["complete"] += int(r["complete"] and all(r["reached"]))
        cell["crash"] += int(r["crash"])
        cell["follows"] += int(r["follow"] is not None or "follow" in r["kinds"])
        cell["follows_held"] += int(r["follow"] == SUCCESS)
        cell["cpu_s"] += r["cpu_s"]
    return [{"aircraft": a, "condition": c, **v} for (a, c), v in table.items()]


def markdown(rows: list[dict], suite: PlanSuite, seed: int) -> str:
    lines = [f"**plan suite {suite.name}**: {len(rows)} plans, seeds {seed}.., "
             f"{sum(r['cpu_s'] for r in rows) / 60:.1f} CPU-minutes", "",
             "| aircraft | condition | plans | every item reached | crash | follows held |",
             "|---|---|---|---|---|---|"]
    for c in condition_table(rows):
        lines.append(f"| {c['aircraft']} | {c['condition']} | {c['plans']} | {c['complete']} "
                     f"({c['complete'] / c['plans']:.0%}) | {c['crash']} | {c['follows_held']} of {c['follows']} |")
    lines += ["", "| aircraft | item kind | items | reached |", "|---|---|---|---|"]
    for i in item_table(rows):
        lines.append(f"| {i['aircraft']} | {i['kind']} | {i['items']} | {i['reached']} ({i['share']:.1%}) |")
    return "\n".join(lines) + "\n"


__all__ = ["PlanCondition", "PlanFlight", "PlanSuite", "condition_table", "fly_plan", "item_table",
           "load_plan_suite", "markdown", "random_plan", "run_plan_suite"]
