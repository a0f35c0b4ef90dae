"""Every `modpilot ...` command the docs give parses with the real parser, and what it names exists.

The command lines of README.md, docs/*.md, modules/README.md, modules/*/README.md and every
modules/*/*/MODEL_CARD.md: the code blocks' lines and the inline code spans that start with
``modpilot`` (or ``.venv/bin/modpilot``). A complete command must pass ``parse_args`` (nothing is
run), and the shipped things it names must be there: module folders (by path or shipped name), module
graphs, missions, scenarios, aircraft, and any path into the checkout. A synopsis -- a span with a
placeholder (an upper-case word such as FILE|JSON or MODULE, ``typeN``), ``...``, or alternatives
``a|b`` -- can only be checked so far: its subcommand and each ``--option`` it names must exist.
"""
from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

from modpilot.cli import _parser

ROOT = Path(__file__).resolve().parents[2]
DOCS = sorted([ROOT / "README.md", *ROOT.glob("docs/*.md"), ROOT / "modules" / "README.md",
               *ROOT.glob("modules/*/README.md"), *ROOT.glob("modules/*/*/MODEL_CARD.md")])
COMMAND = re.compile(r"^(?:\$\s+)?(?:\.venv/bin/)?(modpilot\s+[a-z].*)$")  # a shell line's command
SPAN = re.compile(r"`([^`]+)`")  # paired from the left, as Markdown pairs them
SPAN_COMMAND = re.compile(r"(?:\.venv/bin/)?(modpilot\s+[a-z].*)")
CHECKOUT_DIRS = ("modules/", "docs/", "sitl/", "companion/", "training/", "aircraft/", "mavlink_defs/", "bench/")
MODULE_VALUES = ("modules", "module", "init_from", "residual_over", "teacher", "imitate")


def documented_commands() -> list[tuple[str, str]]:
    """(where, command) for every command line of the docs: a code block's line (``where`` ends in
    "code") or an inline span."""
    found = []
    for doc in DOCS:
        fenced, lines = False, doc.read_text().splitlines()
        for number, line in enumerate(lines, 1):
            where = f"{doc.relative_to(ROOT)}:{number}"
            following = number  # the index of the next line
            while line.endswith("\\") and following < len(lines):  # a shell line continued, over any number of lines
                line = line[:-1] + " " + lines[following].strip()
                lines[following] = ""
                following += 1
            if line.lstrip().startswith("```"):
                fenced = not fenced
                continue
            text = line.strip()
            if fenced or line.startswith("    ") and text.startswith(("modpilot ", ".venv/bin/modpilot ")):
                # a code block: the line's commands (a && b, a &)
                if text.startswith("#"):
                    continue
                for part in re.split(r"\s&&\s|\s;\s|\s&(?:\s|$)", text):
                    match = COMMAND.search(part.split(" #", 1)[0].strip())
                    if match and not part.lstrip().startswith(("#", "`")):
                        found.append((f"{where} code", match.group(1).strip()))
                if fenced:
                    continue
            found += [(where, m.group(1)) for m in map(SPAN_COMMAND.fullmatch, SPAN.findall(line)) if m]
    return found


PLACEHOLDER = re.compile(r"(^|[/:=])[A-Z][A-Z_]*($|[/:.])")  # FILE, RUN_DIR, modules/paper/NAME, HEAD_IP:6379


def _is_placeholder(token: str) -> bool:
    """A synopsis' stand-in: ``...``, alternatives ``a|b``, an upper-case word (not a MAVLink message name,
    as `modpilot tlog --types` takes), or ``typeN``."""
    from modpilot.mavlink_defs import modpilot as dialect

    if hasattr(dialect, f"MAVLINK_MSG_ID_{token}"):
        return False
    return "..." in token or "|" in token or "typeN" in token or bool(PLACEHOLDER.search(token))


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def _checkout_path(token: str) -> bool:
    return token.startswith(CHECKOUT_DIRS) and ":" not in token


# what argparse says of a command line that names a subcommand and options without all their values:
# in prose, a mention of the option (`modpilot sitl --link`), checked as a synopsis
MENTION = ("the following arguments are required", "expected one argument", "expected at least one argument",
           "is required")


class ParseError(Exception):
    """argparse's error message, raised instead of its exit."""


def _raise(self, message):
    raise ParseError(message)


def _check_names(args: argparse.Namespace, tokens: list[str]) -> None:
    """What a complete command names exists: shipped things by their own lookup, checkout paths as files."""
    from modpilot.companion.contract import resolve_module
    from modpilot.companion.missions import load_mission
    from modpilot.companion.modules import load_graph
    from modpilot.sitl import available_aircraft
    from modpilot.sitl.scenario import load_scenario

    def local(value) -> bool:  # a run folder or a home path: the user's, not the checkout's
        return isinstance(value, str) and not value.startswith(("~", "/"))

    def shipped(value) -> bool:  # a shipped name (no suffix) or a file of the checkout; else the user's own file
        return local(value) and (not Path(value).suffix or _checkout_path(value))

    for name in MODULE_VALUES:
        values = getattr(args, name, None)
        for value in values if isinstance(values, list) else [values]:
            if local(value):
                resolve_module(value)
    if shipped(getattr(args, "graph", None)):
        load_graph(args.graph)
    missions = getattr(args, "mission", None)
    for mission in missions if isinstance(missions, list) else [missions]:
        if shipped(mission):
            load_mission(mission)
    if shipped(getattr(args, "scenario", None)):
        load_scenario(args.scenario)
    if tokens and shipped(getattr(args, "suite", None)):
        from modpilot.training.plan_suite import load_plan_suite
        from modpilot.training.suite import load_suite

        (load_plan_suite if getattr(args.run, "__name__", "") == "run_plan_suite" else load_suite)(args.suite)
    if isinstance(getattr(args, "aircraft", None), str):
        assert args.aircraft in available_aircraft(), args.aircraft
    for token in tokens:
        if _checkout_path(token):
            assert (ROOT / token).exists(), f"{token}: no such file or folder in the checkout"


COMMANDS = documented_commands()


def test_the_docs_give_commands_to_check():
    files = {where.split(":")[0] for where, _ in COMMANDS}
    assert len(COMMANDS) > 100 and "README.md" in files and "docs/ground-station.md" in files
    assert any(f.endswith("MODEL_CARD.md") for f in files) and "modules/learned/README.md" in files


@pytest.mark.parametrize("where, command", COMMANDS, ids=[f"{w} {c[:60]}" for w, c in COMMANDS])
def test_a_documented_command_parses_and_names_what_exists(where, command, monkeypatch):
    monkeypatch.chdir(ROOT)  # the docs' relative paths are the checkout's
    tokens = shlex.split(command)[1:]  # after "modpilot"
    parser = _parser()
    commands = _subparsers(parser)
    assert tokens[0] in commands, f"{where}: `{command}`: no subcommand {tokens[0]!r}"
    assert not re.search(r"<[^>]*>", command), f"{where}: `{command}`: a <placeholder> is no command to run"
    known = commands[tokens[0]]._option_string_actions
    for token in tokens[1:]:  # every option it names is one of the subcommand's (what --help lists)
        if token.startswith("--"):
            assert token.split("=", 1)[0] in known, f"{where}: `{command}`: {tokens[0]} has no option {token}"
    if any(_is_placeholder(t) for t in tokens[1:]) or "--help" in tokens:  # a synopsis, or help: no more to check
        return
    monkeypatch.setattr(argparse.ArgumentParser, "error", _raise)
    try:
        args = parser.parse_args(tokens)
    except ParseError as exc:
        if not where.endswith("code") and any(m in str(exc) for m in MENTION):
            return  # prose naming a subcommand or an option, not a command to run
        raise AssertionError(f"{where}: `{command}` does not parse: {exc}") from None
    try:
        _check_names(args, tokens[1:])
    except (ValueError, OSError, AssertionError) as exc:
        raise AssertionError(f"{where}: `{command}`: {exc}") from None


@pytest.mark.parametrize("command, reason", [
    ("modpilot eval modules/paper/module3 <module4> --episodes 20", "a <placeholder>"),
    ("modpilot eval modules/type1-approach --episodes 10", "no module 'modules/type1-approach'"),
    ("modpilot eval modules/residual/type1-approach --episode 10", "has no option --episode"),
    ("modpilot demo --scenario aproach+track", "unknown scenario 'aproach+track'"),
    ("modpilot companion --graph modules/type3.toml", "no module graph modules/type3.toml; did you mean"),
    ("modpilot train --mission trak-hold --run-dir ~/r", "unknown mission 'trak-hold'"),
    ("modpilot sitl --speed fast", "does not parse"),
])
def test_a_wrong_command_in_the_docs_is_caught(command, reason, monkeypatch):
    with pytest.raises(AssertionError, match=re.escape(reason)):
        test_a_documented_command_parses_and_names_what_exists("a doc:1 code", command, monkeypatch)
