"""The module graph: which trained policy flies, and when it hands over to the next.

A graph file (TOML) lists modules in order; each flies its mission until that mission's
success condition hands over to the next (the paper's Module #1 approach -> Module #2
tracking; any number of modules, the paper's future work)::

    [[modules]]
    name = "module1"
    path = "../modules/uav_type1-approach"   # a module folder, relative to this file
    mission = "approach"                      # a mission name or .toml path

The 5-step observation history carries over the handover, re-expressed from the point
where the next module's mission begins (``companion.observation``: x, y reference). Mission end -- success of the
last module, crash, overtake, timeout -- is detected with ``companion.missions``, the same
conditions training used (at the final goal G: no curriculum on board).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavlink_defs.manual_control import StickCommand

from .action import action_to_stick
from .contract import ModuleError, module_name, read_contract  # noqa: F401  (module_name: re-exported)
from .geometry import Geometry, ned_offset_m, relative_geometry
from .missions import CRASH, NEAR_MISS, OVERTAKE, SUCCESS, TIMEOUT, Mission, load_mission
from .observation import STATE_SIZE, ObservationStack, state_vector

TERMINATION_CODES = {None: 0, SUCCESS: 1, CRASH: 2, OVERTAKE: 3, TIMEOUT: 4, NEAR_MISS: 5}  # MODPILOT_TERMINATION


@dataclass(frozen=True)
class ModuleSpec:
    name: str
    path: Path
    mission: Mission


def load_graph(path: str | Path) -> list[ModuleSpec]:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ModuleError(f"cannot read module graph {path}: {exc}") from exc
    entries = data.get("modules")
    if not isinstance(entries, list) or not entries:
        raise ModuleError(f"{path}: expected one or more [[modules]] tables")
    specs = []
    for i, entry in enumerate(entries):
        missing = {"name", "path", "mission"} - set(entry)
        if missing:
            raise ModuleError(f"{path}: modules[{i}] lacks {sorted(missing)}")
        folder = (path.parent / entry["path"]).resolve()
        mission = load_mission(entry["mission"])
        _check_fits(folder, mission, f"{path}: modules[{i}] ({entry['name']!r})")
        specs.append(ModuleSpec(entry["name"], folder, mission))
    return specs


def _check_fits(folder: Path, mission: Mission, where: str) -> None:
    """A module flies missions of the kind it was made for: refuse a graph that pairs it with another."""
    contract = read_contract(folder)
    made_for = [load_mission(m).kind for m in contract.missions]
    if made_for != [mission.kind]:
        raise ModuleError(f"{where}: module {folder} was made for missions {contract.missions} (kind "
                          f"{'+'.join(made_for)}); the graph asks it to fly {mission.name!r} (kind {mission.kind})")


def graph_from_folders(folders: list[str | Path]) -> list[ModuleSpec]:
    """A graph of module folders in the given order, each flying the mission it was trained on."""
    specs = []
    for folder in folders:
        folder = Path(folder)
        contract = read_contract(folder)
        if len(contract.missions) != 1:
            raise ModuleError(f"{folder} was trained on {contract.missions}: a graph module flies one mission")
        specs.append(ModuleSpec(module_name(folder), folder, load_mission(contract.missions[0])))
    return specs


class ModularPilot:
    """Decides one action per agent step from the telemetry picture, handing over between modules."""

    def __init__(self, specs: list[ModuleSpec], policies: list):
        if len(specs) != len(policies) or not specs:
            raise ValueError("one policy per module spec, at least one")
        steps = {s.mission.agent_step_s for s in specs}
        if len(steps) != 1:
            raise ModuleError(f"modules must share one agent step, got {sorted(steps)}")
        self.specs, self.policies = specs, policies
        self.agent_step_s = steps.pop()
        self.active = 0
        self.handovers = 0
        self.phase_steps = 0
        self.decisions = 0
        self.termination: str | None = None
        self.judge = specs[0].mission.judge()  # the active mission's hold timer and failures
        self.geometry: Geometry | None = None
        self._stack = ObservationStack()
        self.reference: tuple[float, float] | None = None  # (lat, lon) of x = y = 0: the active mission's start
        self._started = False
        self.last_state = np.zeros(0)

    @property
    def done(self) -> bool:
        return self.termination is not None

    @property
    def spec(self) -> ModuleSpec:
        return self.specs[self.active]

    def decide(self, own, target, ref_lat_deg: float, ref_lon_deg: float) -> tuple[StickCommand | None, list[dict]]:
        """The stick command for this step (None once the mission has ended) and the events it caused."""
        events: list[dict] = []
        if self.done:
            return None, events
        g = relative_geometry(own, target)
        self.geometry = g
        if self.reference is None:  # the first module's mission begins here
            self.reference = (ref_lat_deg, ref_lon_deg)
        state = state_vector(own, g, *self.reference)
        obs = self._stack.push(state) if self._started else self._stack.reset(state)
        self._started = True
        while True:  # a handover can be followed by the next module's immediate end
            reason = self.judge.update(g, own.alt_m, own.theta_rad, own.psi_rad, self.phase_steps)
            if reason == SUCCESS and self.active < len(self.specs) - 1:
                events.append({"event": "handover", "from": self.spec.name,
                               "to": self.specs[self.active + 1].name, "D_m": g.distance_m,
                               "AA_deg": math.degrees(g.aspect_angle_rad), "steps": self.phase_steps})
                self.active += 1
                self.handovers += 1
                self.phase_steps = 0
                self.judge = self.spec.mission.judge()
                # the next module's mission begins here: x, y from this point (companion.observation)
                north, east, _ = ned_offset_m(*self.reference, own.alt_m, own.lat_deg, own.lon_deg, own.alt_m)
                obs = self._stack.move_reference(north, east)
                self.reference = (own.lat_deg, own.lon_deg)
                continue
            break
        self.last_state = obs[-STATE_SIZE:]
        if reason is not None:
            self.termination = reason
            events.append({"event": "success" if reason == SUCCESS else "failure", "reason": reason,
                           "module": self.spec.name, "D_m": g.distance_m,
                           "AA_deg": math.degrees(g.aspect_angle_rad), "steps": self.phase_steps})
            return None, events
        action = self.policies[self.active].act(obs)
        if not np.all(np.isfinite(action)):
            events.append({"event": "nonfinite_action", "module": self.spec.name})
            action = np.array([0.0, 0.0, 0.7, 0.0], dtype=np.float32)  # neutral stick, cruise throttle
        self.phase_steps += 1
        self.decisions += 1
        return action_to_stick(action), events
