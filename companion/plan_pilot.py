"""Flying the vehicle's mission plan as a chain of N modules chosen at run time from its items.

A **plan graph** (``modules/type1-plan.toml``) names the module of each kind of item::

    aircraft = "uav_type1"
    follow = "type1.toml"          # DO_FOLLOW: this module graph's chain (approach -> track), its handovers

    [items.waypoint]               # NAV_WAYPOINT
    name = "goto"
    path = "baseline/point-stabilised"
    [items.loiter]                 # NAV_LOITER_UNLIM / _TURNS / _TIME
    ...
    [items.return]                 # NAV_RETURN_TO_LAUNCH
    ...

Paths resolve as a module graph's do (relative to the file, else a shipped module). ``PlanPilot`` flies the
item the vehicle says is current (MISSION_CURRENT): a position item with its module through a virtual
target (``companion.plan_flight``: the point, or the carrot on its circle); a follow with a fresh
``ModularPilot`` of the follow chain, whose missions the companion judges as always -- when the chain
succeeds (the track held), the follow held and the companion moves the plan on (MISSION_SET_CURRENT of the
next item: ``move_on``); when it fails the plan moves on too, with an ``item_failed`` event. DO_CHANGE_SPEED
sets the speed of the position items after it. The plan is done when the vehicle says it is complete.

The vehicle judges every other item reached (``sitl.plan``); each change of item is an ``item`` event
(seq, kind, module), each MISSION_ITEM_REACHED a ``reached`` event.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from modpilot.mavlink_defs import modpilot as _mav
from modpilot.mavlink_defs.flight_modes import AUTO
from modpilot.mavlink_defs.mission_items import RELATIVE_FRAMES

from .action import action_to_stick
from .contract import ModuleError
from .geometry import relative_geometry
from .missions import SUCCESS
from .modules import ModularPilot, ModuleSpec, _graph_file, _module_folder, graph_aircraft, load_graph
from .observation import ObservationStack, state_vector
from .plan_client import PlanEntry
from .plan_flight import item_target
from .policy import load_pilot

POSITION_KINDS = ("waypoint", "loiter", "return")
LOITER_RADIUS_M = 3000.0  # sitl.plan.LOITER_RADIUS_M: a loiter's p3 of 0, a return's circle
MISSION_STATE_COMPLETE = _mav.MISSION_STATE_COMPLETE
IN_MISSION_MODE = 1  # MISSION_CURRENT.mission_mode: the vehicle is in a mode that flies its plan (AUTO)


class ItemMission(NamedTuple):
    """What the status calls a position item's mission: its kind (the vehicle judges it)."""

    name: str
    agent_step_s: float = 0.2


@dataclass
class PlanGraph:
    aircraft: str | None
    points: dict[str, ModuleSpec]  # item kind -> its module (mission: the kind)
    follow: list[ModuleSpec]  # the follow item's chain
    path: Path


def load_plan_graph(path: str | Path) -> PlanGraph:
    """The plan graph file (see the module's docstring); ModuleError naming what is missing or wrong."""
    path = _graph_file(Path(path).expanduser())
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ModuleError(f"cannot read plan graph {path}: {exc}") from exc
    items = data.get("items")
    if not isinstance(items, dict) or set(POSITION_KINDS) - set(items):
        raise ModuleError(f"{path}: expected [items.waypoint], [items.loiter] and [items.return] tables (each "
                          "with name and path)")
    unknown = sorted(set(items) - set(POSITION_KINDS))
    if unknown:
        raise ModuleError(f"{path}: unknown item kind(s) {unknown}: expected {list(POSITION_KINDS)} (a follow's "
                          "modules are the graph named by follow = ...)")
    points = {}
    for kind in POSITION_KINDS:
        entry = items[kind]
        if not isinstance(entry, dict) or {"name", "path"} - set(entry):
            raise ModuleError(f"{path}: [items.{kind}] needs name and path")
        folder = _module_folder(path, entry["path"], f"{path}: items.{kind} ({entry['name']!r})")
        points[kind] = ModuleSpec(entry["name"], folder, ItemMission(kind))
    if "follow" not in data:
        raise ModuleError(f"{path}: expected follow = \"GRAPH\" (the module graph a DO_FOLLOW flies, e.g. "
                          "\"type1.toml\")")
    follow_path = path.parent / data["follow"]
    follow_path = follow_path if follow_path.is_file() else Path(data["follow"])
    follow = load_graph(follow_path)
    aircraft = data.get("aircraft")
    follow_aircraft = graph_aircraft(follow_path)
    if aircraft and follow_aircraft and aircraft != follow_aircraft:
        raise ModuleError(f"{path}: made for {aircraft}, its follow graph {data['follow']} for {follow_aircraft}")
    return PlanGraph(aircraft, points, follow, path)


class PlanPilot:
    """The runner's pilot for a plan (``ModularPilot``'s interface): see the module's docstring.
    ``entries``: the vehicle's plan; ``home``: (lat, lon, alt AMSL) of HOME_POSITION."""

    def __init__(self, graph: PlanGraph, entries: list[PlanEntry], home: tuple[float, float, float],
                 trim_throttle: float | None = None, aircraft: str | None = None):
        if not entries:
            raise ValueError("a plan of no items: nothing to fly")
        self.graph, self.entries, self.home = graph, entries, home
        self.trim_throttle = trim_throttle
        self.specs = [graph.points[k] for k in POSITION_KINDS] + list(graph.follow)
        self.policies = [load_pilot(s.path, aircraft=aircraft) for s in self.specs]
        self.agent_step_s = 0.2
        self.current = 0
        self.complete = False
        self.termination: str | None = None
        self.decisions = 0
        self.phase_steps = 0  # decisions of the item in flight
        self.geometry = None
        self.last_state = np.zeros(0)
        self.follow: ModularPilot | None = None
        self._flying: tuple[int, str] | None = None  # (seq, kind) of the item flown last
        self._module = 0  # index into specs / policies
        self._stack = ObservationStack()
        self._fresh = True
        self._throttle: float | None = None
        self._stick = None
        self._reached_seen = 0
        self._moved_on: int | None = None  # the seq a finished follow asked the vehicle to move to
        self._handovers_before = 0  # the handovers of follows flown before

    # ------------------------------------------------------------------ the runner's view
    @property
    def active(self) -> int:
        return self._module

    @property
    def spec(self) -> ModuleSpec:
        return self.specs[self._module]

    @property
    def handovers(self) -> int:
        """The follow chains' handovers (the task's: the SITL starts the target's next manoeuvre on each)."""
        return self._handovers_before + (self.follow.handovers if self.follow is not None else 0)

    @property
    def done(self) -> bool:
        return self.complete

    @property
    def flight_mode(self) -> str:
        return AUTO  # the vehicle flies the plan; the items' modules fly through its stabilised loops

    @property
    def item(self) -> tuple[int, str]:
        """(seq, kind) of the item in flight."""
        return self.current, self.entries[min(self.current, len(self.entries) - 1)].kind

    def point(self, seq: int) -> tuple[float, float, float]:
        """Item ``seq``'s point (lat, lon, alt AMSL), as the vehicle keeps it (``sitl.plan.PlanProgress.point``):
        a return's is home, a DO item's the last position item's before it."""
        for e in reversed(self.entries[: seq + 1]):
            if e.kind in ("waypoint", "loiter"):
                return e.lat_deg, e.lon_deg, e.z + (self.home[2] if e.frame in RELATIVE_FRAMES else 0.0)
            if e.kind == "return":
                return self.home
        return self.home

    def speed_at(self, seq: int) -> float | None:
        """The DO_CHANGE_SPEED in force at item ``seq`` (p2 m/s), None for the cruise."""
        for e in reversed(self.entries[:seq]):
            if e.kind == "change_speed" and e.param2 > 0:
                return e.param2
        return None

    # ------------------------------------------------------------------ flying
    def update(self, mission_current: tuple[int, int, int, int] | None, reached: list[int]) -> list[dict]:
        """The vehicle's MISSION_CURRENT and the MISSION_ITEM_REACHEDs heard so far: ``reached`` events."""
        events = [{"event": "reached", "seq": s, "item_kind": self.entries[s].kind}
                  for s in reached[self._reached_seen:] if 0 <= s < len(self.entries)]
        self._reached_seen = len(reached)
        if mission_current is not None:
            seq, total, state, _ = mission_current
            if state == MISSION_STATE_COMPLETE and not self.complete:
                self.complete, self.termination = True, SUCCESS
                events.append({"event": "plan_complete", "items": len(self.entries)})
            elif 0 <= seq < len(self.entries):
                self.current = seq
        return events

    def decide(self, own, target, ref_lat_deg: float, ref_lon_deg: float):
        """(stick, events) for this step; None once the plan is complete."""
        if self.complete:
            return None, []
        events: list[dict] = []
        seq, kind = self.item
        if kind == "change_speed":  # reached the moment it is current: fly on to the last point meanwhile
            kind = "loiter"
        if (seq, kind) != self._flying:
            events += self._begin(seq, kind)
        self.phase_steps += 1
        if kind == "follow":
            stick, follow_events = self.follow.decide(own, target, ref_lat_deg, ref_lon_deg)
            events += follow_events
            self.geometry, self.last_state = self.follow.geometry, self.follow.last_state
            self._module = len(POSITION_KINDS) + self.follow.active
            if self.follow.done and self._moved_on != seq + 1:
                self._moved_on = seq + 1
                ok = self.follow.termination == SUCCESS
                events.append({"event": "follow_done" if ok else "item_failed", "seq": seq,
                               "termination": self.follow.termination, "move_to": seq + 1})
            if stick is None:
                stick = self._stick  # the follow ended: hold the last command until the plan moves on
        else:
            stick = self._fly_point(seq, kind, own)
        self._stick = stick
        self.decisions += 1
        return stick, events

    def _begin(self, seq: int, kind: str) -> list[dict]:
        """A new item in flight: its module reset (bumpless: the throttle held), an ``item`` event."""
        if self.follow is not None:
            self._handovers_before += self.follow.handovers
            self.follow = None
        self._flying, self.phase_steps = (seq, kind), 0
        if kind == "follow":
            n = len(POSITION_KINDS)
            self.follow = ModularPilot(self.specs[n:], self.policies[n:], trim_throttle=self.trim_throttle)
            self._module = n
            name = " -> ".join(s.name for s in self.specs[n:])
        elif kind in POSITION_KINDS:
            self._module = POSITION_KINDS.index(kind)
            pilot = self.policies[self._module]
            pilot.reset(trim_throttle=self.trim_throttle, held_throttle=self._throttle)
            speed = self.speed_at(seq)
            pilot.speed_mps = speed if speed is not None else pilot.gains.speed_mps
            self._fresh = True
            name = self.spec.name
        else:
            raise ModuleError(f"plan item {seq}: kind {kind!r} has no module (expected one of "
                              f"{list(POSITION_KINDS) + ['follow', 'change_speed']})")
        return [{"event": "item", "seq": seq, "item_kind": kind, "module": name}]

    def _fly_point(self, seq: int, kind: str, own):
        e = self.entries[seq]
        if e.kind == "loiter":  # p3: the radius (0: the default), its sign the direction (< 0 counter-clockwise)
            radius, clockwise = abs(e.param3) or LOITER_RADIUS_M, e.param3 >= 0.0
        else:  # a return's circle about home, or the last point's while a DO item is current
            radius, clockwise = LOITER_RADIUS_M, True
        virtual = item_target(kind, self.point(seq), radius, clockwise, own)
        self.geometry = relative_geometry(own, virtual)
        vector = state_vector(own, self.geometry, self.home[0], self.home[1])
        obs = self._stack.reset(vector) if self._fresh else self._stack.push(vector)
        self._fresh = False
        self.last_state = vector
        action = self.policies[self._module].act(obs)
        if not np.all(np.isfinite(action)):
            action = np.array([0.0, 0.0, 0.7, 0.0], dtype=np.float32)
        self._throttle = float(np.clip(action[2], 0.0, 1.0))
        return action_to_stick(action)


__all__ = ["ItemMission", "PlanGraph", "PlanPilot", "load_plan_graph"]
