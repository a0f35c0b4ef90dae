"""No side restates the wire contract: sysids, compids, ports, custom modes, phases and
terminations are written by name (``mavlink_defs.identity``, ``mavlink_defs.modes``), never as
bare numbers, in the code of sitl/, companion/, training/, modpilot/ and bench/.

The scan reads each module's syntax tree (strings, docstrings and comments are not code) and
reports an int literal

* equal to a port base or a compid of ours (14540, 14550, 7447, 18570, 191, 190), anywhere;
* compared with, assigned to, or given as the default of a watched name: one with a token
  ``sysid``, ``compid``, ``port``, ``custom_mode``, ``mission_phase`` or ``termination``
  (``control_sysid``, ``peer_port``), a MAVLink header or target field (``srcSystem``,
  ``target_system``, ``target``...), ``get_srcSystem()`` / ``get_srcComponent()``, or a constant
  named ``PHASE_*``, ``TERMINATION*``, ``CUSTOM_MODE*``;
* passed, by keyword or by position, as such a parameter: of a ``MAVLink_*_message``
  constructor (positions from the dialect's own signatures: HEARTBEAT's custom_mode,
  MODPILOT_MODULE_STATUS's mission_phase ...) or of a function defined in the scanned code or
  in mavlink_defs (``TelemetryBuilder.heartbeat(status, custom_mode)``, ``UdpLink.send(msg, sysid)``).

``phase`` alone is not watched: in ``companion.sequence``, the env and flight records it is the
index of the active module, not MODPILOT_PHASE. ``test_a_planted_literal_is_found`` shows
what is caught; ``test_named_values_pass`` what is not.
"""
from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import pytest

from modpilot.mavlink_defs import modpilot as dialect

ROOT = Path(__file__).resolve().parents[2]
SCANNED = ("sitl", "companion", "training", "modpilot", "bench")
WIRE_NUMBERS = {14540, 14550, 7447, 18570, 191, 190}
WATCHED_TOKEN = re.compile(r"(?:^|_)(?:sysid|compid|port|custom_mode|mission_phase|termination)s?(?:$|_)", re.I)
WATCHED_NAMES = {"srcSystem", "srcComponent", "target_system", "target_component", "target", "src", "source",
                 "sender", "last_termination"}
WATCHED_CONSTANTS = ("PHASE_", "TERMINATION", "CUSTOM_MODE")
SOURCE_CALLS = {"get_srcSystem", "get_srcComponent"}


def _is_watched(name: str) -> bool:
    return (name in WATCHED_NAMES or bool(WATCHED_TOKEN.search(name))
            or (name.isupper() and name.startswith(WATCHED_CONSTANTS)))


def _name_of(node) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    return None


def _watched_expr(node) -> bool:
    """A watched name, a header call (``msg.get_srcSystem()``), or a tuple holding one."""
    if isinstance(node, (ast.Tuple, ast.List)):
        return any(_watched_expr(e) for e in node.elts)
    if isinstance(node, ast.Call):
        return _name_of(node.func) in SOURCE_CALLS
    name = _name_of(node)
    return name is not None and _is_watched(name)


def _int_literals(node):
    """The int literals of an expression (bools are not numbers here), but not indices
    (``link.peer[1]``, ``sock.getsockname()[1]``: positions, not wire values)."""
    if isinstance(node, ast.Constant) and type(node.value) is int:
        yield node
    for field, child in ast.iter_fields(node):
        if isinstance(node, ast.Subscript) and field == "slice":
            continue
        for sub in child if isinstance(child, list) else [child]:
            if isinstance(sub, ast.AST):
                yield from _int_literals(sub)


def _message_params() -> dict[str, list[str]]:
    """``MAVLink_x_message`` -> its constructor's parameters, from the dialect itself."""
    return {name: list(inspect.signature(cls.__init__).parameters)[1:]
            for name, cls in vars(dialect).items()
            if name.startswith("MAVLink_") and name.endswith("_message") and isinstance(cls, type)}


def _function_params(trees) -> dict[str, list[list[str]]]:
    """Every function name defined in ``trees`` -> its positional parameters (each definition)."""
    params: dict[str, list[list[str]]] = {}
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                names = [a.arg for a in node.args.posonlyargs + node.args.args]
                if names and names[0] in ("self", "cls"):
                    names = names[1:]
                params.setdefault(node.name, []).append(names)
    return params


def _parse(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


def _files(folders) -> list[Path]:
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py"))


MESSAGE_PARAMS = _message_params()
DEFINED_PARAMS = _function_params(_parse(p) for p in _files(SCANNED + ("mavlink_defs",))
                                  if p.name != "modpilot.py" or p.parent.name != "mavlink_defs")


def find_literals(source: str, where: str = "<snippet>") -> list[str]:
    """``where:line: why`` for every bare wire number in ``source``."""
    tree = ast.parse(source)
    found: dict[tuple[int, int], str] = {}

    def flag(node, why: str) -> None:
        found.setdefault((node.lineno, node.col_offset), f"{where}:{node.lineno}: {node.value} {why}")

    def flag_in(expr, why: str) -> None:
        for lit in _int_literals(expr):
            flag(lit, why)

    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and type(node.value) is int and node.value in WIRE_NUMBERS:
            flag(node, "is a port base or compid: name it (mavlink_defs.identity)")
        elif isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            for i, operand in enumerate(operands):
                if _watched_expr(operand):
                    for other in operands[:i] + operands[i + 1:]:
                        flag_in(other, f"compared with {ast.unparse(operand)}")
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)) and node.value is not None:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            named = [t for target in targets for t in (target.elts if isinstance(target, ast.Tuple) else [target])]
            watched = [t for t in named if _watched_expr(t)]
            if watched:
                flag_in(node.value, f"assigned to {ast.unparse(watched[0])}")
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            args = node.args
            positional = args.posonlyargs + args.args
            pairs = list(zip(positional[len(positional) - len(args.defaults):], args.defaults))
            pairs += [(a, d) for a, d in zip(args.kwonlyargs, args.kw_defaults) if d is not None]
            for arg, default in pairs:
                if _is_watched(arg.arg):
                    flag_in(default, f"as the default of {arg.arg}")
        elif isinstance(node, ast.Call):
            for kw in node.keywords:
                if kw.arg is not None and _is_watched(kw.arg):
                    flag_in(kw.value, f"as {kw.arg}=")
            func = _name_of(node.func)
            signatures = ([MESSAGE_PARAMS[func]] if func in MESSAGE_PARAMS else DEFINED_PARAMS.get(func, []))
            for i, arg in enumerate(node.args):
                params = {s[i] for s in signatures if i < len(s)}
                watched = sorted(p for p in params if _is_watched(p))
                if watched and isinstance(arg, (ast.Constant, ast.UnaryOp, ast.Tuple)):
                    flag_in(arg, f"as {func}'s {watched[0]}")
    return [found[k] for k in sorted(found)]


@pytest.mark.parametrize("path", _files(SCANNED), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_wire_number_is_written_outside_mavlink_defs(path):
    found = find_literals(path.read_text(), str(path.relative_to(ROOT)))
    assert not found, "name these from mavlink_defs (identity, modes):\n" + "\n".join(found)


@pytest.mark.parametrize("snippet", [
    "sock.bind(('127.0.0.1', 14540))",
    "def listen(port=14550): ...",
    "control_compid: int = 191",
    "link.send(msg, sysid=1, compid=1)",
    "link.send(msg, 2, 1)",  # UdpLink.send(msg, sysid, compid): by position
    "ok = msg.get_srcSystem() == 2",
    "ok = (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1)",
    "if target not in (None, 0, OWN_SYSID): pass",
    "OWN_SYSID, TARGET_SYSID = 1, 2",
    "PHASE_WAITING, PHASE_FLYING = range(2)",
    "TERMINATION_CODES = {None: 0, 'success': 1}",
    "self.mission_phase = 4",
    "tb.heartbeat(status, 0)",  # TelemetryBuilder.heartbeat(system_status, custom_mode)
    "d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 1, d.MAV_STATE_ACTIVE, 3)",
    "d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, custom_mode=2, system_status=4)",
    "d.MAVLink_modpilot_module_status_message(0, 1.0, 2.0, 3.0, 0, 0, 0, 1, 2, b'm')",
    "d.MAVLink_command_long_message(1, 1, d.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)",
    "failsafe = msg.custom_mode == 1",
])
def test_a_planted_literal_is_found(snippet):
    assert find_literals(snippet), f"not caught: {snippet}"


@pytest.mark.parametrize("snippet", [
    "self.phase = 0",  # the index of the active module (companion.sequence), not MODPILOT_PHASE
    "self.counters['other_sysid'] += 1",
    "link.send(msg, sysid=OWN_SYSID, compid=AUTOPILOT_COMPID)",
    "if target not in (None, BROADCAST, OWN_SYSID): pass",
    "d.MAVLink_heartbeat_message(d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, base_mode=0, "
    "custom_mode=NO_CUSTOM_MODE, system_status=d.MAV_STATE_ACTIVE, mavlink_version=3)",
    "d.MAVLink_command_long_message(OWN_SYSID, AUTOPILOT_COMPID, d.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)",
    "ok = 0 <= value <= 255",  # a uint8 range, no sysid in sight
])
def test_named_values_pass(snippet):
    assert find_literals(snippet) == []
