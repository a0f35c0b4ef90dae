"""What the command groups share: a config dataclass filled from the parsed options, a long run's
Ctrl-C as one line and exit 130, and the wire's numbers as the help texts say them (from
``mavlink_defs.identity``, never restated)."""
from __future__ import annotations

import argparse
import functools
from dataclasses import fields

from modpilot.mavlink_defs.identity import INSTANCES, PORT_STRIDE
from modpilot.progress import interrupted

INSTANCE_RANGE = f"{INSTANCES[0]}..{INSTANCES[-1]}"  # "0..99"
PER_INSTANCE = f"instance N: ports + {PORT_STRIDE} N"  # how instance N's ports follow from instance 0's
PORT_SHIFT = f"{PORT_STRIDE} x N"  # "every port + 20 x N"


def config_from(cls, args: argparse.Namespace, **computed):
    """A ``cls`` (a config dataclass) from parsed options: every field from the option whose dest is
    the field's name -- the option's default is the field's own -- and ``computed`` for the few the
    command line says another way (a flag's negation, a value resolved from others)."""
    given = {f.name: getattr(args, f.name) for f in fields(cls) if f.init and hasattr(args, f.name)}
    return cls(**{**given, **computed})


def add_section(group, section: str, cls, helps: dict[str, str]) -> None:
    """One option per field of ``cls`` (a config section: ``TrainConfig.ppo``), ``--SECTION-FIELD``, its
    dest ``SECTION.FIELD``, its default the field's own; ``helps``: each field's help."""
    defaults = cls()
    for f in fields(cls):
        default = getattr(defaults, f.name)
        group.add_argument(f"--{section}-{f.name.replace('_', '-')}", dest=f"{section}.{f.name}", type=type(default),
                           default=default, metavar=f.name.upper(), help=f"{helps[f.name]} (default: %(default)s)")


def section_from(cls, args: argparse.Namespace, section: str):
    """The ``cls`` section filled from the options :func:`add_section` made."""
    return cls(**{f.name: getattr(args, f"{section}.{f.name}") for f in fields(cls)})


def ctrl_c_says(what: str):
    """A long command's run: Ctrl-C is one line, ``interrupted: <what>``, no traceback, and exit 130
    (``modpilot.progress.interrupted``)."""
    def wrap(run):
        @functools.wraps(run)
        def guarded(args: argparse.Namespace, console) -> int:
            try:
                return run(args, console)
            except KeyboardInterrupt:
                return interrupted(what)

        return guarded

    return wrap
