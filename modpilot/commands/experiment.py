"""``modpilot experiment``: the paper's Experiments 1-4 at a profile, one run per (experiment, seed),
scheduled by training.sweep, and their tables."""
from __future__ import annotations

import argparse
import time

from rich.console import Console
from rich.markup import escape

from .common import ctrl_c_says


def add_parser(sub) -> None:
    x = sub.add_parser("experiment", help="run the paper's Experiments 1-4 and tabulate them",
                       description="Run the paper's experiments (1-1 ... 4-2) at a profile, with their "
                       "dependencies first (2-1 needs 1-1's module, ...), reusing finished runs in --out; "
                       "write results.md (our tables beside the paper's), score plots and 3-D trajectories.")
    x.add_argument("ids", nargs="+", metavar="EXPT", help="experiment ids, e.g. 1-1 2-1 3-1 4-1, or 'all'")
    x.add_argument("--profile", default="smoke", help=f"the budgets to run at, a profile of the plan: {_profiles()} "
                   "(default: %(default)s)")
    x.add_argument("--out", default="~/modpilot-runs/experiments", help="output folder (default: %(default)s)")
    x.add_argument("--seed", type=int, default=0, help="first seed (default: %(default)s)")
    x.add_argument("--seeds", type=int, default=1, metavar="K",
                   help="run every experiment with K seeds (SEED .. SEED+K-1); tables show mean ± std (default: "
                   "%(default)s)")
    x.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="local: worker processes on the local machine; ray: Ray tasks (pip install "
                   "'modpilot[cluster]') (default: %(default)s)")
    x.add_argument("--workers", type=int, default=2,
                   help="runs at a time: local worker processes, or the CPUs of Ray's private local cluster "
                   "(default: %(default)s)")
    x.add_argument("--ray-address", metavar="ADDR", help="join this Ray cluster (e.g. 10.0.0.5:6379) instead of "
                   "starting a private one on 127.0.0.1")
    x.add_argument("--plan", help="an experiment plan TOML (default: training/experiments.toml)")
    x.set_defaults(run=run_experiment)


def _profiles() -> str:
    """The default plan's profiles with the first words of their descriptions, for --profile's help.

    Read with tomllib alone: importing training.experiments would pull torch and SB3 into
    every command's start (``modpilot sitl`` 1.6 s -> 6.5 s)."""
    import tomllib
    from importlib.util import find_spec
    from pathlib import Path

    plan = Path(find_spec("modpilot.training").submodule_search_locations[0]) / "experiments.toml"
    try:
        profiles = tomllib.loads(plan.read_text())["profiles"]
    except (OSError, tomllib.TOMLDecodeError, KeyError) as exc:
        return f"(the plan cannot be read: {exc})".replace("%", "%%")
    return ", ".join(f"{name} ({p.get('description', '').split(':')[0].split(';')[0].strip()})"
                     for name, p in profiles.items()).replace("%", "%%")


# Ctrl-C to the sweep or to its whole process group
@ctrl_c_says("the sweep stopped, every worker with it; finished runs are kept in the output folder, "
             "and the same command resumes the others from their checkpoints")
def run_experiment(args: argparse.Namespace, console: Console) -> int:
    from pathlib import Path

    from modpilot.training.experiments import check_plan, load_plan
    from modpilot.training.sweep import LocalBackend, Sweep

    if args.seeds < 1:
        raise ValueError(f"--seeds {args.seeds}: expected >= 1")
    if args.ray_address and args.backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    plan = load_plan(args.plan) if args.plan else load_plan()
    ids = sorted(plan["experiments"]) if args.ids == ["all"] else args.ids
    out = Path(args.out).expanduser() / args.profile

    def log(text: str) -> None:
        console.print(f"[dim]{time.strftime('%H:%M:%S')}[/] {escape(text)}", highlight=False)

    seeds = list(range(args.seed, args.seed + args.seeds))
    sweep = Sweep(ids, seeds, profile=args.profile, out=out, plan_file=args.plan, log=log)
    check_plan(sweep.ids, seeds, args.profile, sweep.plan)  # a configuration error: once, before any worker
    log(f"{len(sweep.runs)} runs ({len(sweep.ids)} experiments x {args.seeds} seed(s)) on {args.backend}, "
        f"output {out}")
    if args.backend == "ray":
        try:
            from modpilot.training.ray_backend import RayBackend
        except ImportError as exc:
            raise ValueError(f"--backend ray needs Ray: pip install 'modpilot[cluster]' ({exc})") from None
    backend = RayBackend(args.ray_address, workers=args.workers, log=log) if args.backend == "ray" \
        else LocalBackend(args.workers, log=log)
    results = sweep.run(backend)  # on the way out, however it ends, its backend stops every worker
    console.print((out / "results.md").read_text(), markup=False, highlight=False, soft_wrap=True)
    console.print(f"{len(results)} runs; results, plots and runs in {out}", markup=False, highlight=False)
    return 0
