"""The layers, read from the code: which package may import which, and no import circle.

Every ``import`` in a module counts, also one inside a function (a lazy import is still a
dependency): ``mavlink_defs`` imports no other package of ours; ``sitl`` only mavlink_defs and
the aircraft data; the companion only mavlink_defs and the shipped modules' data (never sitl or
training: it learns the world through MAVLink); ``modpilot.datafiles`` sits below them all. A
module kind's loader is named as an entry-point string (``companion.kinds``), not imported, and
so is no arrow here.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"mavlink_defs": "modpilot.mavlink_defs", "sitl": "modpilot.sitl", "companion": "modpilot.companion",
           "training": "modpilot.training", "modpilot": "modpilot", "aircraft": "modpilot.aircraft",
           "modules": "modpilot.modules"}
BELOW_ALL = "modpilot.datafiles"
MAY_IMPORT = {  # layer -> the other layers it may import
    "modpilot.mavlink_defs": set(),
    BELOW_ALL: set(),
    "modpilot.sitl": {"modpilot.mavlink_defs", "modpilot.aircraft", BELOW_ALL},
    "modpilot.companion": {"modpilot.mavlink_defs", "modpilot.modules", BELOW_ALL},
    "modpilot.training": {"modpilot.companion", "modpilot.sitl", "modpilot.mavlink_defs", "modpilot.modules",
                          "modpilot.aircraft", BELOW_ALL},
}


def _modules() -> dict[str, Path]:
    found = {}
    for folder, package in FOLDERS.items():
        for path in (ROOT / folder).rglob("*.py"):
            parts = [p for p in path.relative_to(ROOT / folder).with_suffix("").parts if p != "__init__"]
            found[".".join([package, *parts])] = path
    return found


MODULES = _modules()


def imports_of(source: str, name: str, is_package: bool = False) -> set[str]:
    """The modules of ours that module ``name`` imports, anywhere in it (relative imports resolved)."""
    here = name.split(".") if is_package else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(here[:len(here) - node.level + 1] + ([node.module] if node.module else [])) \
                if node.level else node.module
            targets = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(t for t in targets if t in MODULES)
    return found - {name}


GRAPH = {name: imports_of(path.read_text(), name, path.name == "__init__.py") for name, path in MODULES.items()}


def layer(name: str) -> str:
    if name == BELOW_ALL:
        return BELOW_ALL
    return max((p for p in FOLDERS.values() if name == p or name.startswith(p + ".")), key=len)


@pytest.mark.parametrize("name", sorted(n for n in MODULES if layer(n) in MAY_IMPORT))
def test_a_module_imports_only_the_layers_below_it(name):
    wrong = sorted(t for t in GRAPH[name] if layer(t) != layer(name) and layer(t) not in MAY_IMPORT[layer(name)])
    assert not wrong, f"{name} ({layer(name)}) may import only {sorted(MAY_IMPORT[layer(name)])}, imports {wrong}"


def test_no_module_imports_itself_back():
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(GRAPH[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while not part or part[-1] != v:
                part.append(stack.pop())
                on_stack.discard(part[-1])
            if len(part) > 1:
                circles.append(sorted(part))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


def test_a_lazy_or_relative_import_is_seen():
    source = ("from .contract import read_contract\n"
              "def load():\n    from modpilot.training.env import MissionEnv\n    import modpilot.sitl.world\n")
    assert imports_of(source, "modpilot.companion.residual") == {
        "modpilot.companion.contract", "modpilot.training.env", "modpilot.sitl.world"}
    assert imports_of("from . import geometry\n", "modpilot.companion", is_package=True) == {
        "modpilot.companion.geometry"}
