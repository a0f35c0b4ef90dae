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
conditions training used (at the final goal G: no curriculum on board), by the same
``companion.sequence.MissionSequence`` the training env flies.

Each module flies in the flight mode its contract names (``flight_mode``: "manual" or
"stabilised"); ``ModularPilot.flight_mode`` is the active module's, which the companion sets on
the vehicle before the module flies (and the evaluation on its env).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modpilot.mavlink_defs.manual_control import StickCommand

from .action import action_to_stick
from .contract import ModuleError, module_name, read_contract, resolve_module  # noqa: F401  (module_name: re-exported)
from .geometry import Geometry, relative_geometry
from .judged_target import TargetFit
from .missions import SUCCESS, Mission, load_mission
from .observation import STATE_SIZE, ObservationStack, state_vector
from .sequence import MissionSequence



JUDGE_WINDOW_S = 8.0  # the target reports the mission judge fits (companion.judged_target)


@dataclass(frozen=True)
class ModuleSpec:
    name: str
    path: Path
    mission: Mission


def load_graph(path: str | Path) -> list[ModuleSpec]:
    """The graph file's modules in order. A module's ``path`` is relative to the graph file; where no
    folder is there, a shipped module of that name (``baseline/pursuit-track``, as ``modpilot eval``
    resolves names), so a copied graph flies the shipped modules it names."""
    path = _graph_file(Path(path).expanduser())
    if not path.is_file():
        raise ModuleError(f"no module graph {path}{_graph_hint(path)}")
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
        folder = _module_folder(path, entry["path"], f"{path}: modules[{i}] ({entry['name']!r})")
        mission = load_mission(entry["mission"])
        _check_fits(folder, mission, f"{path}: modules[{i}] ({entry['name']!r})")
        specs.append(ModuleSpec(entry["name"], folder, mission))
    return specs


def _graph_file(path: Path) -> Path:
    """A graph file as given, or a shipped one by its checkout path or name (modules/type1.toml, type1.toml)."""
    if path.is_file() or path.is_absolute():
        return path
    from modpilot.modules import MODULES_DIR

    for candidate in (MODULES_DIR.parent / path, MODULES_DIR / path):
        if candidate.is_file():
            return candidate
    return path  # not there: load_graph says so


def graph_aircraft(path: str | Path) -> str | None:
    """The aircraft a graph file names (``aircraft = "uav_type1"`` at its top: the graph was made for it),
    or None for a graph any aircraft may fly (the guidance law's)."""
    path = _graph_file(Path(path).expanduser())
    try:
        aircraft = tomllib.loads(path.read_text()).get("aircraft")
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ModuleError(f"cannot read module graph {path}: {exc}") from exc
    if aircraft is not None and not isinstance(aircraft, str):
        raise ModuleError(f"{path}: aircraft = {aircraft!r}: expected an aircraft's name (uav_type1)")
    return aircraft


def check_graph_aircraft(path: str | Path, aircraft: str | None) -> str | None:
    """The aircraft to fly graph ``path`` on: ``aircraft`` if given, else the graph's own; one that is not
    the graph's is refused in one line (a type 2 graph flown on type 1 would be type 1's table)."""
    own = graph_aircraft(path)
    if aircraft and own and aircraft != own:
        raise ModuleError(f"graph {path} is made for {own}, not {aircraft}: give --aircraft {own}, or a graph "
                          f"of {aircraft}")
    return aircraft or own


def _module_folder(graph: Path, given: str, where: str) -> Path:
    """A graph entry's module folder: relative to the graph file, else a shipped module of that name."""
    folder = (graph.parent / given).resolve()
    if (folder / "module.json").is_file():
        return folder
    try:
        return resolve_module(given)
    except ModuleError:
        raise ModuleError(f"{where}: no module at {folder} (a module's path is relative to the graph file) and no "
                          f"shipped module {given!r} (`modpilot eval --help` lists how shipped names resolve)") from None


def _graph_hint(path: Path) -> str:
    """ " -- did you mean ...?" with the shipped graphs' closest name, and where they are."""
    import difflib

    from modpilot.modules import MODULES_DIR

    shipped = sorted(str(p.relative_to(MODULES_DIR.parent)) for p in MODULES_DIR.rglob("*.toml")
                     if p.is_file() and "[[modules]]" in p.read_text())
    close = difflib.get_close_matches(str(path), shipped, n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]}?" if close else ""
    return f"{hint} (shipped graphs: {', '.join(shipped[:6])}{', ...' if len(shipped) > 6 else ''})"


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
        folder = resolve_module(folder)
        contract = read_contract(folder)
        if len(contract.missions) != 1:
            raise ModuleError(f"{folder} was trained on {contract.missions}: a graph module flies one mission")
        specs.append(ModuleSpec(module_name(folder), folder, load_mission(contract.missions[0])))
    return specs


def flight_mode_of(pilot) -> str | None:
    """The flight mode ``pilot`` flies in: its contract's ``flight_mode``; None for a pilot without a
    contract (a model being trained, evaluated as it learns: it flies in the mode its env was given)."""
    contract = getattr(pilot, "contract", None)
    return None if contract is None else contract.flight_mode


class ModularPilot:
    """Decides one action per agent step from the telemetry picture, handing over between modules.

    The missions, the handover and the end are :class:`~companion.sequence.MissionSequence`'s,
    the same object the training env flies. The first picture begins the flight (x = y = 0
    at ``ref``); every later one is the picture after one flown step and is judged.
    ``fly_on_after_success``: after the last mission's success the last module keeps flying
    (the evaluation's after-success window; the vehicle then flies on too) instead of
    returning None.
    """

    def __init__(self, specs: list[ModuleSpec], policies: list, fly_on_after_success: bool = False,
                 trim_throttle: float | None = None):
        if len(specs) != len(policies) or not specs:
            raise ValueError("one policy per module spec, at least one")
        steps = {s.mission.agent_step_s for s in specs}
        if len(steps) != 1:
            raise ModuleError(f"modules must share one agent step, got {sorted(steps)}")
        self.specs, self.policies = specs, policies
        self.sequence = MissionSequence([s.mission for s in specs], [s.name for s in specs])
        self.agent_step_s = self.sequence.agent_step_s
        self.fly_on_after_success = fly_on_after_success
        self.trim_throttle = trim_throttle  # the flight's trim: the first module starts from it (None: its default)
        self._throttle: float | None = None  # the last command's throttle: a handover's held throttle
        self.decisions = 0
        self.geometry: Geometry | None = None
        self._stack = ObservationStack()
        # the judge sees the target's recent reports fitted (companion.judged_target), the modules the telemetry
        self._judged = TargetFit(JUDGE_WINDOW_S, specs[0].mission.agent_step_s)
        self._started = False
        self.last_state = np.zeros(0)

    # what the runner reports: the sequence's state
    @property
    def active(self) -> int:
        return self.sequence.phase

    @property
    def handovers(self) -> int:
        return self.sequence.handovers

    @property
    def phase_steps(self) -> int:
        return self.sequence.phase_steps

    @property
    def termination(self) -> str | None:
        return self.sequence.termination

    @property
    def reference(self) -> tuple[float, float] | None:
        return self.sequence.reference if self._started else None

    @property
    def done(self) -> bool:
        return self.sequence.done

    @property
    def spec(self) -> ModuleSpec:
        return self.specs[self.active]

    @property
    def flight_mode(self) -> str | None:
        """The active module's flight mode (its contract's); what the vehicle must fly its commands in."""
        return flight_mode_of(self.policies[self.active])

    def decide(self, own, target, ref_lat_deg: float, ref_lon_deg: float) -> tuple[StickCommand | None, list[dict]]:
        """The stick command for this step (None once the mission has ended) and the events it caused."""
        events: list[dict] = []
        flying_on = self.done and self.fly_on_after_success and self.termination == SUCCESS
        if self.done and not flying_on:
            return None, events
        g = relative_geometry(own, target)
        self.geometry = g
        if not self._started:  # the first module's mission begins here
            self.sequence.begin(ref_lat_deg, ref_lon_deg)
            self._judged.update(target)
            self.policies[0].reset(trim_throttle=self.trim_throttle)
            self._stack.reset(state_vector(own, g, *self.sequence.reference))
            self._started = True
            obs = self._stack.vector()
        else:
            obs = self._stack.push(state_vector(own, g, *self.sequence.reference))
            if not flying_on:
                judged = relative_geometry(own, self._judged.update(target))
                verdict = self.sequence.judge(judged, own.alt_m, own.theta_rad, own.psi_rad, own.lat_deg,
                                              own.lon_deg)
                events.extend(verdict.events)
                if verdict.moved_m is not None:
                    obs = self._stack.move_reference(*verdict.moved_m)
                if verdict.handover:  # bumpless: the next module knows the throttle the last one held
                    self.policies[self.active].reset(trim_throttle=self.trim_throttle, held_throttle=self._throttle)
                if verdict.reason is not None and not (verdict.reason == SUCCESS and self.fly_on_after_success):
                    self.last_state = obs[-STATE_SIZE:]
                    return None, events
        self.last_state = obs[-STATE_SIZE:]
        action = self.policies[self.active].act(obs)
        if not np.all(np.isfinite(action)):
            events.append({"event": "nonfinite_action", "module": self.spec.name})
            action = np.array([0.0, 0.0, 0.7, 0.0], dtype=np.float32)  # neutral stick, cruise throttle
        self.decisions += 1
        self._throttle = float(np.clip(action[2], 0.0, 1.0))
        return action_to_stick(action), events
