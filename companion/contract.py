"""A saved module's contract: what its policy was trained against, checked when loaded.

Shared by training (which writes it beside ``model.zip``) and the companion (which refuses
a module that does not fit its observation layout and action mapping). A mismatch fails
with a message that shows both sides.
"""
from __future__ import annotations

import difflib
import json
import os
import platform
import subprocess
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .action import ACTION_MAPPING_VERSION
from .kinds import KINDS, MODULE_KINDS
from .observation import OBSERVATION_SIZE, OBSERVATION_VERSION

CONTRACT_FILE = "module.json"
MODEL_FILE = "model.zip"
# What flies a module (its "kind": "sac", the default of module.json files older than this field,
# "guidance", "residual", "learned"): the table of companion.kinds.
# The flight modes a module can fly in (its contract's ``flight_mode``): "manual" -- the paper's
# direct stick, the vehicle's default; "stabilised" -- MANUAL_CONTROL x / y are pitch / roll
# angle targets flown by the vehicle's inner loops (ArduPlane FBWA, PX4 Stabilized).
FLIGHT_MODES = ("manual", "stabilised")
ANY_AIRCRAFT = "any"  # the aircraft of a module whose kind reads no airframe input (kinds: any_aircraft)


class ModuleError(ValueError):
    """A module folder that is missing, corrupt, or whose contract does not match."""


@dataclass
class Contract:
    aircraft: str
    missions: list[str]
    reward: str
    observation_version: int = OBSERVATION_VERSION
    observation_size: int = OBSERVATION_SIZE
    action_mapping_version: int = ACTION_MAPPING_VERSION
    command: str = ""
    seed: int | None = None
    env_steps: int = 0
    episodes: int = 0
    wall_time_s: float = 0.0
    machine: str = field(default_factory=lambda: f"{platform.node()} {platform.machine()} {os.cpu_count()} cores")
    code_version: str = field(default_factory=lambda: code_version())
    init_from: str | None = None
    hyperparameters: dict = field(default_factory=dict)
    kind: str = "sac"
    algo: str = "sac"  # the learner that made a "sac"-kind module: sac, tqc, crossq (training.algorithms)
    flight_mode: str = "manual"  # the vehicle mode the module flies in (FLIGHT_MODES)
    features: str = ""  # a "learned" module's input: the feature set of companion.features ("" = the observation)
    action_repeat: int = 1  # a "learned" module decides every N agent steps and holds its action between (N x 0.2 s)


def code_version() -> str:
    try:
        from importlib.metadata import version

        package = version("modpilot")
    except Exception:  # not installed (a source checkout on sys.path)
        package = "0+unknown"
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).resolve().parent, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{package}+{commit}" if commit else package


def module_name(folder: str | Path) -> str:
    """A module's display name: its folder's, or the run's for ``<run>/module``."""
    folder = Path(folder)
    return folder.parent.name if folder.name == "module" else folder.name


def write_contract(folder: Path, contract: Contract) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / (CONTRACT_FILE + ".tmp")
    tmp.write_text(json.dumps(asdict(contract), indent=2))
    tmp.replace(folder / CONTRACT_FILE)


def shipped_modules() -> list[str]:
    """The module folders that ship (relative to modules/: "type1-track", "baseline/pursuit-track", ...)."""
    from modpilot.modules import MODULES_DIR

    return sorted(str(p.parent.relative_to(MODULES_DIR)) for p in MODULES_DIR.rglob(CONTRACT_FILE)
                  if p.parent.name != "base")  # a residual module's copy of its base is not a module of its own


def resolve_module(folder: str | Path) -> Path:
    """A module folder as given, or a shipped module by name.

    ``modules/paper/module1`` (the checkout's path), ``paper/module1`` or ``baseline/pursuit-track``
    (a name under modules/) find the shipped module in the checkout and in an installed
    package alike; a folder that exists is taken as it is."""
    from modpilot.modules import MODULES_DIR

    path = Path(folder).expanduser()
    if (path / CONTRACT_FILE).is_file() or path.is_absolute():
        return path
    for candidate in (MODULES_DIR.parent / path, MODULES_DIR / path):
        if (candidate / CONTRACT_FILE).is_file():
            return candidate
    if path.exists():
        return path  # a folder that is not a module: read_contract says so
    names = shipped_modules()
    close = difflib.get_close_matches(str(path).removeprefix("modules/"), names, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise ModuleError(f"no module {str(folder)!r}: not a folder here, nor a shipped module.{hint} Shipped: "
                      f"{', '.join(names)}")


def read_contract(folder: Path) -> Contract:
    path = Path(folder) / CONTRACT_FILE
    if not path.is_file():
        raise ModuleError(f"{folder} is not a module: no {CONTRACT_FILE} (expected a folder written "
                          "by `modpilot train`)")
    try:
        data = json.loads(path.read_text())
        contract = Contract(**data)
    except (ValueError, TypeError) as exc:
        raise ModuleError(f"corrupt module contract {path}: {exc}") from exc
    if contract.kind not in MODULE_KINDS:
        close = difflib.get_close_matches(str(contract.kind), MODULE_KINDS, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        kinds = ", ".join(f"{kind.name!r}: {kind.summary}" for kind in KINDS.values())
        raise ModuleError(f"{path}: kind = {contract.kind!r} is not a module kind.{hint} Expected one of "
                          f"{MODULE_KINDS} ({kinds})")
    if contract.flight_mode not in FLIGHT_MODES:
        close = difflib.get_close_matches(str(contract.flight_mode), FLIGHT_MODES, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ModuleError(f"{path}: flight_mode = {contract.flight_mode!r} is not a flight mode.{hint} Expected one "
                          f"of {FLIGHT_MODES}")
    if isinstance(contract.action_repeat, bool) or not isinstance(contract.action_repeat, int) \
            or contract.action_repeat < 1:
        raise ModuleError(f"{path}: action_repeat = {contract.action_repeat!r}: expected a whole number of agent "
                          "steps >= 1 (1: a decision every step)")
    return contract


def check_contract(contract: Contract, *, aircraft: str | None = None, missions: list[str] | None = None,
                   where: str = "") -> None:
    """Fail, showing both sides, if ``contract`` does not fit the current code (and the request)."""
    problems = []
    if contract.observation_version != OBSERVATION_VERSION or contract.observation_size != OBSERVATION_SIZE:
        problems.append(f"observation layout: module v{contract.observation_version} "
                        f"({contract.observation_size} inputs), this code v{OBSERVATION_VERSION} "
                        f"({OBSERVATION_SIZE} inputs)")
    if contract.action_mapping_version != ACTION_MAPPING_VERSION:
        problems.append(f"action mapping: module v{contract.action_mapping_version}, "
                        f"this code v{ACTION_MAPPING_VERSION}")
    kind = KINDS.get(contract.kind)
    any_aircraft = kind is not None and kind.any_aircraft and contract.aircraft == ANY_AIRCRAFT
    if aircraft is not None and contract.aircraft != aircraft and not any_aircraft:
        problems.append(f"aircraft: module {contract.aircraft!r}, requested {aircraft!r}")
    if missions is not None and list(contract.missions) != list(missions):
        problems.append(f"missions: module {contract.missions}, requested {list(missions)}")
    if problems:
        raise ModuleError(f"module {where} does not match: " + "; ".join(problems))
