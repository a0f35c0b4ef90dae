"""The ``modpilot`` subcommands, one file per group, each with its parsers and its runs side by side:
``add_parser(sub)`` registers the group's subcommands, each with ``set_defaults(run=handler)``, and
``modpilot.cli`` calls ``args.run(args, console)``. ``GROUPS`` is their order in ``modpilot --help``."""
from . import evaluate, experiment, fly, ground, train, vehicle

GROUPS = (fly, train, evaluate, experiment, vehicle, ground)

__all__ = ["GROUPS"]
