"""The ``modpilot`` command: the top-level parser, the console and ``main()``; the subcommands are
``modpilot.commands``, one file per group, each parser beside its run:

* ``commands.fly``: ``aircraft`` (the aircraft; ``--report`` flight-tests them), ``fly`` (a scenario
  flown with the stick neutral, in the simulated world alone)
* ``commands.train``: ``train`` (one module, ``training.train`` / ``training.dagger``),
  ``ship-module`` (a run made ready to ship), ``ensemble`` (learned modules joined, their actions
  averaged), ``training-curve`` (a run's progress)
* ``commands.evaluate``: ``eval``, ``suite``, ``suite-compare`` (a pilot judged on seeded flights), ``modules``
  (the shipped modules and graphs: ``modpilot.catalogue``)
* ``commands.experiment``: ``experiment`` (the paper's Experiments 1-4, tabulated)
* ``commands.vehicle``: ``sitl`` (the simulated vehicle over MAVLink), ``companion`` (the pilot on board)
* ``commands.ground``: ``monitor``, ``plot``, ``demo``, ``export-acmi``, ``tlog`` (what a person runs,
  watches and looks at afterwards)

An error a command raises (a bad input, a busy port, a refused vehicle) is one line on stderr and
exit 2; Ctrl-C in a long command is one line and exit 130 (``modpilot.progress``).
"""
from __future__ import annotations

import argparse
import os
import sys

from rich.console import Console
from rich.markup import escape

from modpilot.sitl import SitlError

from . import __version__
from .commands import GROUPS

REDIRECTED_WIDTH = 250  # columns of output that goes to a file or a pipe (rich's default there: 80)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="modpilot",
        description="modpilot: a JSBSim SITL vehicle speaking MAVLink, flown by modular "
        "reinforcement-learning policies (Choi et al., Drones 2023).",
    )
    p.add_argument("--version", action="version", version=f"modpilot {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for group in GROUPS:
        group.add_parser(sub)
    return p


def make_console(stderr: bool = False) -> Console:
    """rich's console; redirected (not a terminal) it is wide, so that tables and lines are not wrapped
    at 80 columns."""
    console = Console(stderr=stderr)
    return console if console.is_terminal else Console(stderr=stderr, width=REDIRECTED_WIDTH)


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    console = make_console()
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return args.run(args, console)
    except BrokenPipeError:  # the reader went away (`modpilot tlog FILE | head`): stop quietly, as cat does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # Python's own flush at exit must not fail again
        return 141  # 128 + SIGPIPE, what a shell reports for a command cut off by its pipe
    except (SitlError, ValueError, OSError, TimeoutError, RuntimeError) as exc:  # DemoError, RunFailed, ...
        make_console(stderr=True).print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        return 2


if __name__ == "__main__":
    sys.exit(main())
