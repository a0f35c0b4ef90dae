"""The shipped modules and graphs as a catalogue (``modpilot modules``), read from their own files.

A module folder is one with ``module.json`` under ``modules/``: its contract gives the kind, missions,
aircraft, flight mode and learner; its card's records give what it cost (``selection.json``'s CPU
minutes for a learned module, ``hyperparameters.process_cpu_minutes``) and how well it flies (the
first line of ``suite.md`` that ``modpilot ship-module`` writes: suite, flights, overall success). A
graph is a TOML file with ``[[modules]]`` tables: its modules in order and the aircraft it names.
"""
from __future__ import annotations

import json
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from modpilot.modules import MODULES_DIR

SUITE_LINE = re.compile(r"seed (\d+), (\d+) flights, overall success ([\d.]+)%")
SUITE_TITLE = re.compile(r"suite (\S+):")


@dataclass
class ModuleEntry:
    name: str  # the shipped name (its folder under modules/: `modpilot eval NAME` flies it)
    kind: str
    missions: list[str]
    aircraft: str
    flight_mode: str
    learner: str  # the algo that made it ("guidance" for the hand-written law)
    cpu_minutes: float | None  # what training it cost, where its card says
    suite: dict | None  # {"suite", "seed", "flights", "success"} from its suite.md, where it has one


@dataclass
class GraphEntry:
    name: str  # its path under modules/ (`modpilot demo --graph NAME` flies it)
    aircraft: str | None
    modules: list[str] = field(default_factory=list)
    kind: str = "chain"  # "chain": modules flown in order (modpilot demo --graph); "plan": a module per plan item kind


def _suite(folder: Path) -> dict | None:
    path = folder / "suite.md"
    if not path.is_file():
        return None
    text = path.read_text()
    line, title = SUITE_LINE.search(text), SUITE_TITLE.search(text)
    if line is None:
        return None
    return {"suite": title.group(1) if title else None, "seed": int(line.group(1)), "flights": int(line.group(2)),
            "success": float(line.group(3)) / 100.0}


def _cpu_minutes(folder: Path, contract: dict) -> float | None:
    selection = folder / "selection.json"
    if selection.is_file():
        value = json.loads(selection.read_text()).get("process_cpu_minutes")
        if value is not None:
            return float(value)
    value = contract.get("hyperparameters", {}).get("process_cpu_minutes")
    return None if value is None else float(value)


def module_entries(root: Path = MODULES_DIR) -> list[ModuleEntry]:
    entries = []
    for path in sorted(root.rglob("module.json")):
        folder = path.parent
        if any(part == "base" for part in folder.relative_to(root).parts):  # a residual's copy of its base
            continue
        contract = json.loads(path.read_text())
        kind = contract.get("kind", "sac")
        entries.append(ModuleEntry(
            name=str(folder.relative_to(root)), kind=kind, missions=list(contract.get("missions", [])),
            aircraft=contract.get("aircraft", ""), flight_mode=contract.get("flight_mode", "manual"),
            learner="guidance" if kind == "guidance" else contract.get("algo", "sac"),
            cpu_minutes=_cpu_minutes(folder, contract), suite=_suite(folder)))
    return entries


def graph_entries(root: Path = MODULES_DIR) -> list[GraphEntry]:
    entries = []
    for path in sorted(root.rglob("*.toml")):
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError:
            continue
        if isinstance(data.get("items"), dict):  # a plan graph (companion.plan_pilot): a module per item kind
            entries.append(GraphEntry(name=str(path.relative_to(root)), aircraft=data.get("aircraft"),
                                      modules=[f"{kind}: {item.get('path', '')}" for kind, item in data["items"].items()]
                                      + [f"follow: {data.get('follow', '')}"], kind="plan"))
            continue
        if not isinstance(data.get("modules"), list):
            continue  # a module's own TOML (guidance gains, a residual's base)
        entries.append(GraphEntry(name=str(path.relative_to(root)), aircraft=data.get("aircraft"),
                                  modules=[str(m.get("path", "")) for m in data["modules"]]))
    return entries


def catalogue(root: Path = MODULES_DIR) -> dict:
    return {"modules": [asdict(m) for m in module_entries(root)], "graphs": [asdict(g) for g in graph_entries(root)]}


__all__ = ["GraphEntry", "ModuleEntry", "catalogue", "graph_entries", "module_entries"]
