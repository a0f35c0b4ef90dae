"""The ``modpilot`` command. Parsing lives here; the work lives in the packages.

Subcommands so far:

* ``modpilot aircraft`` lists the aircraft that can be flown; ``--report`` flight-tests
  them and prints the figures of ``aircraft/README.md``.
* ``modpilot fly`` flies a scenario in the simulated world with the stick neutral and
  the throttle at trim, and prints the flight and the geometry to the target.
* ``modpilot train`` trains one module with SAC (``training.train``).
* ``modpilot eval`` / ``modpilot suite`` judge a module, a chain or a baseline on seeded
  flights (``training.evaluate``, ``training.suite``; parsers in ``modpilot.cli_eval``).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from modpilot.aircraft import AIRCRAFT_DIR
from modpilot.companion.geometry import relative_geometry
from modpilot.mavlink_defs.flight_modes import FLIGHT_MODE_NAMES
from modpilot.sitl import Controls, SitlError, World, available_aircraft, available_scenarios
from modpilot.sitl.state import M_TO_FT

from . import __version__
from .cli_eval import COMMANDS as EVAL_COMMANDS
from .cli_ground import COMMANDS as GROUND_COMMANDS

REDIRECTED_WIDTH = 250  # columns of output that goes to a file or a pipe (rich's default there: 80)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="modpilot",
        description="modpilot: a JSBSim SITL vehicle speaking MAVLink, flown by modular "
        "reinforcement-learning policies (Choi et al., Drones 2023).",
    )
    p.add_argument("--version", action="version", version=f"modpilot {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    a = sub.add_parser("aircraft", help="list the aircraft; --report flight-tests them",
                       description="List the aircraft modpilot can fly: its own UAVs "
                       "(uav_type1, uav_type2) and every model the jsbsim package ships.")
    a.add_argument("--report", nargs="*", metavar="NAME",
                   help="fly the flight tests on these aircraft (default: uav_type1 uav_type2) "
                   "and print their figures as a Markdown table")
    a.add_argument("--json", action="store_true", help="print JSON instead of a table")

    f = sub.add_parser("fly", help="fly a scenario with neutral stick and trim throttle",
                       description="Fly a scenario in the simulated world (JSBSim own-ship + "
                       "kinematic target) with the stick neutral and the throttle at trim, "
                       "and print the flight and its geometry to the target.")
    f.add_argument("--aircraft", default="uav_type1", help="aircraft name (default: %(default)s)")
    f.add_argument("--scenario", default="track",
                   help=f"scenario name ({', '.join(available_scenarios())}) or a .toml path "
                   "(default: %(default)s)")
    f.add_argument("--seconds", type=float, default=60.0, help="sim time to fly (default: %(default)s)")
    f.add_argument("--seed", type=int, default=0, help="seed of the start noise (default: %(default)s)")
    f.add_argument("--noise", type=float, default=0.0,
                   help="start-noise scale, the curriculum's N (default: %(default)s = nominal start)")
    f.add_argument("--alt-offset-ft", type=float, default=0.0,
                   help="shift the start altitude, in feet (Experiment 4 uses 4000; default: %(default)s)")
    f.add_argument("--every", type=float, default=10.0, metavar="S",
                   help="print a row every S seconds of sim time (and the last one; default: %(default)s)")
    f.add_argument("--json", action="store_true", help="print the samples as JSON")

    from modpilot.companion.contract import FLIGHT_MODES
    from modpilot.training.algorithms import ALGOS
    from modpilot.training.config import DAGGER, DAGGER_LEARNING_RATE, TrainConfig

    d = TrainConfig()
    t = sub.add_parser("train", help="train one module (aircraft x mission) with SAC",
                       description="Train one module with SB3 SAC, Algorithm 2's curriculum and start "
                       "noise. Resumable: run the same command again to continue a killed run from its "
                       "last checkpoint. The trained module is written to RUN_DIR/module. For the task's "
                       "sustained missions (approach-hold, track-hold) the defaults are the learner that "
                       "learned fastest per CPU-minute (docs/training.md): a residual over the guidance law "
                       "(--residual-over baseline/pursuit-MISSION), --reward task, --eval-every 20000; "
                       "--from-scratch trains plain SAC instead. The paper's missions keep plain SAC.")
    t.add_argument("--aircraft", default=d.aircraft, help="aircraft (default: %(default)s)")
    t.add_argument("--mission", nargs="+", default=d.missions, metavar="MISSION",
                   help="mission name(s) or .toml path(s); two in a row (approach track) train one "
                   "network on the combined mission (default: track)")
    t.add_argument("--run-dir", required=True, help="run folder (keep it outside the work tree, "
                   "e.g. ~/modpilot-runs/module2)")
    t.add_argument("--seed", type=int, default=d.seed, help="seed of SAC, the env's starts and noise "
                   "(default: %(default)s)")
    budget = t.add_mutually_exclusive_group()
    budget.add_argument("--env-steps", type=int, default=d.env_steps, help="budget in env steps "
                        "(default: %(default)s)")
    budget.add_argument("--episodes", type=int, help="budget in finished episodes (instead of --env-steps)")
    t.add_argument("--wall-minutes", type=float, metavar="MIN",
                   help="also stop after MIN minutes of wall-clock time (default: no limit)")
    t.add_argument("--cpu-minutes", type=float, metavar="MIN",
                   help="also stop after MIN minutes of the process's CPU time, user + system: a budget that "
                   "other work on the cores does not shrink (default: no limit)")
    t.add_argument("--reward", choices=("paper", "finish", "task"),
                   help=f"reward variant (training.rewards; default: task for the sustained -hold missions, else "
                   f"{d.reward})")
    t.add_argument("--no-curriculum", action="store_true", help="train at the final goal, no start noise")
    t.add_argument("--curriculum-counts", choices=("condition", "score"), default=d.curriculum_counts,
                   help="what grows the curriculum's success counter N (default: %(default)s)")
    t.add_argument("--init-from", metavar="MODULE", help="start from this module's weights (training.transfer): "
                   "a run's RUN/module gives actor and critics, a shipped module (modules/paper/module1) its "
                   "actor.pt with fresh critics; the networks must be as wide as --net-arch")
    t.add_argument("--algo", choices=ALGOS + (DAGGER,), default=d.algo,
                   help="the learner: SB3 SAC, sb3-contrib's TQC / CrossQ, or SBX's (JAX) SAC / CrossQ when "
                   "sbx-rl is installed (training.algorithms); dagger: a learned module (a network over estimated "
                   "features, no guidance law in its loop) taught by a teacher on the states it visits "
                   "(training.dagger) (default: %(default)s)")
    dagger = t.add_argument_group("--algo dagger")
    dagger.add_argument("--teacher", metavar="MODULE", help="the module whose actions label the student's states "
                        "(default: the guidance law of the mission's kind in the module's flight mode, "
                        "baseline/pursuit-track or baseline/pursuit-track-stabilised, ...-approach...)")
    dagger.add_argument("--dagger-episodes", type=int, default=d.dagger_episodes,
                        help="flights per iteration (default: %(default)s)")
    dagger.add_argument("--dagger-beta", type=float, default=d.dagger_beta,
                        help="the teacher flies a flight with probability BETA ** iteration (default: %(default)s)")
    dagger.add_argument("--dagger-gradient-steps", type=int, default=d.dagger_gradient_steps,
                        help="supervised Adam steps per iteration over the aggregated data (default: %(default)s)")
    dagger.add_argument("--teacher-tracking-s", type=float, metavar="S", help="the teacher's control loops follow the "
                        "student's flown actions with this anti-windup time constant (default: at once)")
    dagger.add_argument("--features", default=d.features, help="the network's input, a feature set of "
                        "companion.features (default: %(default)s)")
    dagger.add_argument("--flight-mode", default=d.flight_mode, choices=FLIGHT_MODES,
                        help="the vehicle mode the module flies in (default: %(default)s)")
    learner = t.add_mutually_exclusive_group()
    learner.add_argument("--residual-over", metavar="MODULE", help="train a residual module: SAC learns a "
                         "correction added to this module's command (companion.residual; default: "
                         "baseline/pursuit-approach / -track for approach-hold / track-hold, none otherwise)")
    learner.add_argument("--from-scratch", action="store_true", help="no residual base even for a -hold mission: "
                         "the network alone flies (plain SAC)")
    t.add_argument("--residual-scale", type=float, nargs=4, default=d.residual_scale, metavar=("SX", "SY", "TAU", "RHO"),
                   help="--residual-over: the correction's authority per axis (default: %(default)s)")
    t.add_argument("--sensor-mix", action="store_true",
                   help="train on telemetry drawn per episode (training.sensing.SensorFamily): perfect or 1-3 "
                   "agent steps late, half the episodes with GNSS/ADS-B-grade noise x U(0, 1.5); the "
                   "evaluations during training stay on perfect telemetry")
    t.add_argument("--imitate", metavar="MODULE", help="learn from this module first (e.g. the guidance baseline "
                   "modules/baseline/pursuit-track): its flights fill the replay buffer and the actor clones it")
    t.add_argument("--demo-episodes", type=int, default=d.demo_episodes,
                   help="--imitate: the teacher's flights (default: %(default)s)")
    t.add_argument("--eval-every", type=int, metavar="STEPS",
                   help="evaluate deterministically every STEPS env steps on fixed seeds; keeps RUN/best/ "
                   "(default: 20000 for the -hold missions, else 0 = never)")
    t.add_argument("--eval-episodes", type=int, default=d.eval_episodes, help="flights per evaluation "
                   "(default: %(default)s)")
    t.add_argument("--stop-at", type=float, metavar="SHARE", help="stop once an evaluation's success reaches "
                   "SHARE, e.g. 0.95 (needs --eval-every)")
    t.add_argument("--ent-coef", default=d.ent_coef, help="SAC's entropy coefficient: auto, auto_0.05 (auto from "
                   "0.05: for --imitate) or a number (default: %(default)s)")
    t.add_argument("--net-arch", type=int, nargs="+", default=d.net_arch,
                   help="hidden layer widths of actor and critics (default: %(default)s)")
    t.add_argument("--train-freq", type=int, default=d.train_freq,
                   help="env steps between SAC updates (default: %(default)s)")
    t.add_argument("--gradient-steps", type=int, default=d.gradient_steps,
                   help="gradient steps per update (default: %(default)s)")
    t.add_argument("--batch-size", type=int, default=d.batch_size, help="minibatch size (default: %(default)s)")
    t.add_argument("--learning-rate", type=float,
                   help=f"Adam step size of actor and critics (default: {d.learning_rate}; --algo dagger: the "
                   f"network's, {DAGGER_LEARNING_RATE})")
    t.add_argument("--learning-starts", type=int, default=d.learning_starts,
                   help="env steps of random actions before learning (default: %(default)s)")
    t.add_argument("--buffer-size", type=int, default=d.buffer_size, help="replay buffer capacity "
                   "(default: %(default)s)")
    t.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every, metavar="STEPS",
                   help="save model, replay buffer and curriculum every STEPS env steps; a killed run resumes "
                   "from the last (default: %(default)s)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar (for logs)")

    from .cli_eval import add_parsers as eval_parsers

    eval_parsers(sub)

    sh = sub.add_parser("ship-module", help="make a trained module ready to ship: actor, card, evaluation",
                        description="From RUN_DIR (a modpilot train run) write OUT: module.json, actor.pt "
                        "(the actor alone), episodes.csv, training_curve.png, eval.json (modpilot eval on seeded "
                        "noisy starts) and MODEL_CARD.md. Replay buffers and checkpoints stay in RUN_DIR.")
    sh.add_argument("run_dir", metavar="RUN_DIR", help="a run folder of `modpilot train` (its module/ and episodes.csv)")
    sh.add_argument("out", metavar="OUT", help="e.g. modules/paper/module1")
    sh.add_argument("--title", default="", help="one line for the card, e.g. 'type 1, approach'")
    sh.add_argument("--episodes", type=int, default=100, help="evaluation episodes (default: %(default)s)")
    sh.add_argument("--seed", type=int, default=10_000, help="first evaluation seed (default: %(default)s)")
    sh.add_argument("--noise", type=float, default=10.0, help="start-noise scale N (default: %(default)s)")
    sh.add_argument("--notes", metavar="FILE", help="Markdown appended to the card under 'Notes'")
    sh.add_argument("--snapshot", choices=("module", "best"), default="module",
                    help="RUN_DIR/module (the run's last state) or RUN_DIR/best (its best evaluation during training, "
                    "--eval-every) (default: %(default)s)")
    sh.add_argument("--suite", metavar="DIR", help="a `modpilot suite --out` folder: its table and picture go into "
                    "the card")

    v = sub.add_parser("sitl", help="run the SITL vehicle: the simulated world over MAVLink",
                       description="Run the simulated world as a MAVLink vehicle: own-ship sysid 1, target "
                       "sysid 2 (also as ADSB traffic); ground-station stream to udp 127.0.0.1:14550, companion "
                       "stream to 127.0.0.1:14540 (instance N: ports + 20 N); MANUAL_CONTROL in from sysid 1 "
                       "compid 191. Ctrl-C stops it.")
    v.add_argument("--aircraft", default="uav_type1",
                   help="the own-ship: uav_type1, uav_type2 or any JSBSim model (`modpilot aircraft` lists them; "
                   "default: %(default)s)")
    v.add_argument("--scenario", default="approach",
                   help=f"a shipped scenario ({', '.join(_shipped('modpilot.sitl', 'scenarios', '*.toml'))}) or a .toml path "
                   "(docs/scenarios.md; default: %(default)s)")
    v.add_argument("--seed", type=int, default=0,
                   help="draws the scenario's ranges and the start noise (default: %(default)s)")
    v.add_argument("--noise", type=float, default=0.0, help="start-noise scale N of Table 4 (default: %(default)s)")
    v.add_argument("--alt-offset-ft", type=float, default=0.0,
                   help="start the own-ship this many feet above (+) or below (-) the scenario's altitude "
                   "(default: %(default)s)")
    mode = v.add_mutually_exclusive_group()
    mode.add_argument("--speed", type=float, default=1.0, help="K x real time (default: 1)")
    mode.add_argument("--lockstep", action="store_true",
                      help="advance one control period (0.2 s) per MANUAL_CONTROL received")
    v.add_argument("--instance", type=int, default=0,
                   help="instance 0..99: every port + 20 x N (mavlink_defs.identity.ports; default: %(default)s)")
    v.add_argument("--bind", default="127.0.0.1", help="address the SITL's sockets bind to (default: %(default)s)")
    v.add_argument("--peer", default="127.0.0.1", help="address the streams are sent to (default: %(default)s)")
    v.add_argument("--failsafe-timeout", type=float, default=0.5,
                   help="sim seconds without MANUAL_CONTROL before the failsafe flies (default: %(default)s)")
    v.add_argument("--signing-key", metavar="FILE", help="32-byte key: control and commands must be signed")
    v.add_argument("--tlog", metavar="PATH", help="write a .tlog of everything sent and received")
    v.add_argument("--status-file", metavar="PATH", help="keep a JSON status (counters, timing) here")
    v.add_argument("--max-sim-s", type=float, help="stop after this much sim time")
    v.add_argument("--run-id", type=int, metavar="N", help="report run id N (1..16777215) as the read-only "
                   "parameter MP_RUN_ID, so a launcher's companion can tell its own vehicle from a stray one")
    v.add_argument("--modes", nargs="+", choices=FLIGHT_MODE_NAMES, metavar="MODE",
                   help=f"the flight modes it flies, of {', '.join(FLIGHT_MODE_NAMES)} (manual among them: it starts "
                   "in it); others are DENIED to MAV_CMD_DO_SET_MODE (default: every mode the aircraft has: "
                   "stabilised where it has an aircraft/<name>/stabilised.toml)")
    v.add_argument("--link", metavar="FILE|JSON",
                   help="degrade the companion stream (only: the ground-station stream stays true) as a real link "
                   "would: a TOML file with a [link] table or its fields as JSON, e.g. '{\"own_delay_s\": 0.4, "
                   "\"target_delay_s\": 1.0, \"target_report_hz\": 1}' (docs/scenarios.md: the link); ranges "
                   "are drawn from --seed")

    m = sub.add_parser("companion", help="fly the SITL (or a vehicle) with modular policies over MAVLink",
                       description="The on-board companion: reads the vehicle's and the target's telemetry on "
                       "udp 127.0.0.1:14540 (instance N: ports + 20 N), flies the modules in order (each hands over "
                       "at its mission's success condition), sends MANUAL_CONTROL as sysid 1 compid 191, and "
                       "reports mission status over zenoh (tcp/127.0.0.1:7447; instance N: ports + 20 N). Without "
                       "--graph or --module it flies the shipped graph of the aircraft the vehicle reports (its "
                       "MP_AIRCRAFT parameter: modules/type1.toml for uav_type1, type2.toml for uav_type2). Exits 0 "
                       "when the last module's mission succeeds, 1 when the mission fails, 2 on an error (a busy port, "
                       "no vehicle, a refused vehicle, a stalled lockstep flight), with the reason.")
    src = m.add_mutually_exclusive_group()
    src.add_argument("--module", nargs="+", metavar="DIR", help="module folders, flown in this order")
    src.add_argument("--graph", metavar="FILE", help="a module graph TOML ([[modules]] name, path, mission) "
                     "(default: the shipped graph of the vehicle's aircraft)")
    m.add_argument("--instance", type=int, default=0,
                   help="the SITL instance to fly, 0..99: its ports + 20 x N (default: %(default)s)")
    m.add_argument("--vehicle", help="vehicle name in the zenoh keys (default: uav<instance>)")
    m.add_argument("--lockstep", action="store_true", help="the SITL runs --lockstep: one command per decision")
    m.add_argument("--signing-key", metavar="FILE", help="the SITL's 32-byte signing key")
    m.add_argument("--zenoh-config", metavar="FILE", help="a zenoh config file (replaces the loopback default)")
    m.add_argument("--no-zenoh", action="store_true", help="no status over zenoh")
    m.add_argument("--connect-timeout", type=float, default=30.0, help="seconds to wait for the vehicle (default: %(default)s)")
    m.add_argument("--max-decisions", type=int, help="stop after this many decisions")
    m.add_argument("--record", metavar="FILE", help="write one JSON line per decision (state, stick, positions)")
    m.add_argument("--summary-json", metavar="FILE", help="write the final status snapshot (JSON) here")
    m.add_argument("--zenoh-wait", type=float, default=0.0, metavar="S",
                   help="before flying, wait up to S seconds for a zenoh events subscriber (a monitor)")
    m.add_argument("--expect-run-id", type=int, metavar="ID",
                   help="fly only a vehicle whose MP_RUN_ID parameter is ID (what `modpilot sitl --run-id ID` "
                   "reports); any other is refused with exit 2")
    m.add_argument("--stall-timeout", type=float, default=5.0, metavar="S",
                   help="--lockstep: end the flight (exit 2) when no new telemetry comes for S s (default: "
                   "%(default)s)")

    from .cli_ground import add_parsers as ground_parsers

    ground_parsers(sub)

    c = sub.add_parser("training-curve", help="a training run's progress: table and plot",
                       description="Read RUN_DIR/episodes.csv and print the training progress in blocks "
                       "of episodes (success rates, scores, terminations, curriculum) as Markdown; "
                       "write the score curve as a PNG.")
    c.add_argument("run_dir", metavar="RUN_DIR", help="a run folder of `modpilot train` (its episodes.csv)")
    c.add_argument("--block", type=int, default=25, help="episodes per row (default: %(default)s)")
    c.add_argument("--out", help="PNG path (default: RUN_DIR/training_curve.png)")
    c.add_argument("--title", default="", help="plot title")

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
                   help="local: worker processes on this machine; ray: Ray tasks (pip install "
                   "'modpilot[cluster]') (default: %(default)s)")
    x.add_argument("--workers", type=int, default=2,
                   help="runs at a time: local worker processes, or the CPUs of Ray's private local cluster "
                   "(default: %(default)s)")
    x.add_argument("--ray-address", metavar="ADDR", help="join this Ray cluster (e.g. 10.0.0.5:6379) instead of "
                   "starting a private one on 127.0.0.1")
    x.add_argument("--plan", help="an experiment plan TOML (default: training/experiments.toml)")
    return p


def _shipped(package: str, folder: str, pattern: str) -> list[str]:
    """Names of a package's shipped data files (e.g. sitl's scenarios), found without importing it."""
    from importlib.util import find_spec
    from pathlib import Path

    return sorted(p.stem for p in (Path(find_spec(package).submodule_search_locations[0]) / folder).glob(pattern))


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


def _cmd_aircraft(args: argparse.Namespace, console: Console) -> int:
    if args.report is None:
        catalogue = available_aircraft()
        if args.json:
            print(json.dumps({name: str(path) for name, path in catalogue.items()}, indent=2))
            return 0
        table = Table(title="aircraft")
        table.add_column("name")
        table.add_column("source")
        for name, path in catalogue.items():
            table.add_row(name, "modpilot" if path.is_relative_to(AIRCRAFT_DIR) else "jsbsim package")
        console.print(table)
        return 0
    from modpilot.sitl.flight_test import measure  # the flight tests take a few seconds

    names = args.report or ["uav_type1", "uav_type2"]
    figures = [measure(name) for name in names]
    if args.json:
        print(json.dumps([asdict(f) for f in figures], indent=2))
        return 0
    rows = [
        ("weight (lb)", "weight_lbs", "{:,.0f}"), ("span (ft)", "span_ft", "{:.1f}"),
        ("wing area (ft²)", "wing_area_ft2", "{:.0f}"), ("engines", "engines", "{}"),
        ("static thrust, all engines (lbf)", "static_thrust_lbf", "{:,.0f}"),
        ("thrust-to-weight", "thrust_to_weight", "{:.2f}"),
        ("roll inertia Ixx (slug·ft²)", "ixx_slug_ft2", "{:,.0f}"),
        ("trim throttle at 25,000 ft, 500 ft/s", "trim_throttle", "{:.3f}"),
        ("trim angle of attack (deg)", "trim_alpha_deg", "{:.2f}"),
        ("roll rate at full stick (deg/s)", "roll_rate_dps", "{:.1f}"),
        ("climb rate at full throttle, 500 ft/s (ft/min)", "climb_rate_fpm", "{:,.0f}"),
        ("60 s hands-off: altitude excursion (ft)", "hold_alt_ft", "{:.1f}"),
        ("60 s hands-off: heading excursion (deg)", "hold_hdg_deg", "{:.4f}"),
    ]
    print("| figure | " + " | ".join(f.aircraft for f in figures) + " |")
    print("|---|" + "---|" * len(figures))
    for label, key, fmt in rows:
        print(f"| {label} | " + " | ".join(fmt.format(getattr(f, key)) for f in figures) + " |")
    return 0


def _cmd_fly(args: argparse.Namespace, console: Console) -> int:
    world = World(args.aircraft, args.scenario, seed=args.seed)
    state = world.reset(seed=args.seed, noise_scale=args.noise, alt_offset_m=args.alt_offset_ft / M_TO_FT)
    neutral = Controls(throttle_norm=world.trim.throttle_norm)
    steps = int(round(args.seconds / world.control_period_s))
    every = max(1, int(round(args.every / world.control_period_s)))
    samples = [_sample(state)]
    started = time.perf_counter()
    for i in range(1, steps + 1):
        state = world.step(neutral)
        if i % every == 0 or i == steps:
            samples.append(_sample(state))
    wall_s = time.perf_counter() - started
    if args.json:
        print(json.dumps({"aircraft": args.aircraft, "scenario": world.scenario.name,
                          "trim": asdict(world.trim), "samples": samples,
                          "agent_steps_per_s": steps / wall_s if wall_s else None}, indent=2))
        return 0
    table = Table(title=f"{args.aircraft} · scenario {world.scenario.name} · neutral stick, "
                  f"trim throttle {world.trim.throttle_norm:.3f}")
    columns = {"t_s": "t s", "alt_ft": "alt ft", "tas_fps": "TAS ft/s", "hdg_deg": "hdg °",
               "pitch_deg": "pitch °", "roll_deg": "roll °", "D_km": "D km", "AA_deg": "AA °",
               "HCA_deg": "HCA °"}
    for label in columns.values():
        table.add_column(label, justify="right")
    for s in samples:
        table.add_row(*(f"{s[k]:.2f}" if k == "D_km" else f"{s[k]:.0f}" if k == "alt_ft"
                        else f"{s[k]:.1f}" for k in columns))
    console.print(table)
    console.print(f"{steps} agent steps of {world.control_period_s:.1f} s "
                  f"({world.frames_per_step} JSBSim frames each) in {wall_s:.2f} s wall time: "
                  f"{steps / wall_s:,.0f} agent steps/s")
    return 0


def _sample(state) -> dict[str, float]:
    g = relative_geometry(state.own, state.target)
    own = state.own
    return {
        "t_s": state.time_s, "alt_ft": own.alt_m * M_TO_FT, "tas_fps": own.tas_mps * M_TO_FT,
        "hdg_deg": round(math.degrees(own.psi_rad), 1) % 360.0, "pitch_deg": math.degrees(own.theta_rad),
        "roll_deg": math.degrees(own.phi_rad), "D_km": g.distance_m / 1000.0,
        "AA_deg": math.degrees(g.aspect_angle_rad), "HCA_deg": math.degrees(g.heading_cross_angle_rad),
        "target_hdg_deg": math.degrees(state.target.psi_rad),
    }


def _cmd_train(args: argparse.Namespace, console: Console) -> int:
    from modpilot.training.config import DAGGER, DAGGER_LEARNING_RATE, TrainConfig, resolve_defaults
    from modpilot.training.train import train

    dagger = args.algo == DAGGER
    chosen, taken = resolve_defaults(
        list(args.mission), {"reward": args.reward, "residual_over": args.residual_over, "eval_every": args.eval_every},
        own_start=bool(args.from_scratch or args.imitate or args.init_from or dagger))
    if dagger and args.eval_every is None:
        chosen["eval_every"] = taken["eval_every"] = 10_000
    if taken:  # said, not hidden: the run's config.json and card hold them too
        console.print("defaults for " + " ".join(args.mission) + ": " + ", ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in taken.items()), markup=False, highlight=False)
    cfg = TrainConfig(
        algo=args.algo, aircraft=args.aircraft, missions=list(args.mission), run_dir=args.run_dir, seed=args.seed,
        env_steps=None if args.episodes else args.env_steps, episodes=args.episodes,
        wall_minutes=args.wall_minutes, cpu_minutes=args.cpu_minutes, reward=chosen["reward"],
        curriculum=not args.no_curriculum,
        curriculum_counts=args.curriculum_counts, init_from=args.init_from, net_arch=args.net_arch,
        train_freq=args.train_freq, gradient_steps=args.gradient_steps, batch_size=args.batch_size,
        learning_rate=args.learning_rate or (DAGGER_LEARNING_RATE if dagger else TrainConfig.learning_rate),
        learning_starts=args.learning_starts, buffer_size=args.buffer_size,
        checkpoint_every=args.checkpoint_every, eval_every=chosen["eval_every"], eval_episodes=args.eval_episodes,
        stop_at=args.stop_at, imitate=args.imitate, residual_over=chosen["residual_over"],
        residual_scale=list(args.residual_scale), sensor_mix=args.sensor_mix, demo_episodes=args.demo_episodes, ent_coef=args.ent_coef,
        teacher=args.teacher, dagger_episodes=args.dagger_episodes, dagger_beta=args.dagger_beta,
        dagger_gradient_steps=args.dagger_gradient_steps, features=args.features, flight_mode=args.flight_mode,
        teacher_tracking_s=args.teacher_tracking_s)
    command = "modpilot " + " ".join(sys.argv[1:])
    if dagger:
        from modpilot.training.dagger import Dagger

        run = Dagger(cfg, command)
        module = run.run(log=lambda line: console.print(line, markup=False, highlight=False))
        if module is not None:
            console.print(f"module written to {module}; the best evaluated student: {module.parent / 'best'}",
                          markup=False, highlight=False)
        return 130 if run.interrupted else 0
    module = train(cfg, command=command, progress_bar=not args.no_progress)
    console.print(f"module written to {module}", markup=False, highlight=False)
    return 0


def _ms(value: float | None) -> str:
    """A latency for people: '1.23 ms' (or 'n/a' before the first decision)."""
    return "n/a" if value is None else f"{value:.2f} ms"


def _cmd_ship(args: argparse.Namespace, console: Console) -> int:
    from pathlib import Path

    from modpilot.training.ship import ship_module

    notes = Path(args.notes).read_text() if args.notes else ""
    from .progress import episode_progress

    with episode_progress(args.episodes, f"evaluating {Path(args.out).name}") as on_episode:
        out = ship_module(args.run_dir, args.out, title=args.title, episodes=args.episodes, seed=args.seed,
                          noise_scale=args.noise, notes=notes, on_episode=on_episode, snapshot=args.snapshot,
                          suite_dir=args.suite)
    console.print(f"shipped {out}: {', '.join(sorted(p.name for p in out.iterdir()))}", highlight=False)
    return 0


def _cmd_sitl(args: argparse.Namespace, console: Console) -> int:
    from modpilot.sitl.vehicle import Vehicle, VehicleConfig

    cfg = VehicleConfig(aircraft=args.aircraft, scenario=args.scenario, seed=args.seed, noise_scale=args.noise,
                        alt_offset_ft=args.alt_offset_ft, speed=args.speed, lockstep=args.lockstep,
                        instance=args.instance, bind_host=args.bind, peer_host=args.peer,
                        failsafe_timeout_s=args.failsafe_timeout, signing_key_file=args.signing_key,
                        tlog=args.tlog, status_file=args.status_file, max_sim_s=args.max_sim_s,
                        run_id=args.run_id, modes=tuple(args.modes) if args.modes else None, link=args.link)
    vehicle = Vehicle(cfg)  # PortInUse (an OSError) when a port is taken: main() prints one line, exit 2
    ports = {link.name: link.peer[1] for link in vehicle.links}
    degraded = "" if vehicle.link_model is None else f" (degraded: {_describe_link(vehicle.link_model)})"
    console.print(f"modpilot SITL: {cfg.aircraft} · {cfg.scenario} · "
                  f"{'lockstep' if cfg.lockstep else f'{cfg.speed:g}x real time'} · GCS stream -> "
                  f"{cfg.peer_host}:{ports['gcs']} · companion stream -> {cfg.peer_host}:{ports['companion']}"
                  f"{degraded}", highlight=False)
    vehicle.run()
    s = vehicle.status()
    console.print(f"stopped at sim time {s['sim_time_s']:.1f} s after {s['wall_s']:.1f} s; "
                  f"MANUAL_CONTROL accepted: {s['manual_control']}", highlight=False)
    return 0


def _describe_link(model) -> str:
    """One line of a flight's link: its delays, report rate, dropouts and noise."""
    noise = model.noise
    parts = [f"own {model.own_delay_s:.2f} s late", f"target {model.target_delay_s:.2f} s late",
             f"target reports {'every sample' if not model.target_report_hz else f'{model.target_report_hz:.2f} Hz'}"]
    if model.dropouts_per_min or model.target_dropouts_per_min:
        parts.append(f"dropouts {model.dropouts_per_min:.2f}/min (target {model.target_dropouts_per_min:.2f}/min) "
                     f"of {model.dropout_s[0]:g}-{model.dropout_s[1]:g} s")
    if not noise.silent:
        parts.append(f"noise {noise.position_noise_m:.1f} m own, {noise.target_position_noise_m:.0f} m target (1 sigma)")
    return ", ".join(parts)


def _cmd_companion(args: argparse.Namespace, console: Console) -> int:
    from modpilot.companion.modules import graph_from_folders, load_graph
    from modpilot.companion.runner import Companion, CompanionConfig, CompanionError

    from .demo import shipped_graph

    specs = load_graph(args.graph) if args.graph else graph_from_folders(args.module) if args.module else None
    cfg = CompanionConfig(vehicle=args.vehicle or f"uav{args.instance}", instance=args.instance,
                          lockstep=args.lockstep, signing_key_file=args.signing_key,
                          zenoh_config=args.zenoh_config, zenoh=not args.no_zenoh,
                          connect_timeout_s=args.connect_timeout, max_decisions=args.max_decisions,
                          record=args.record, zenoh_wait_s=args.zenoh_wait, expect_run_id=args.expect_run_id,
                          stall_s=args.stall_timeout)
    companion = Companion(cfg, specs, graph_for=lambda aircraft: load_graph(shipped_graph(aircraft)))

    def describe(specs) -> str:
        return " -> ".join(f"{s.name} ({s.mission.name})" for s in specs)

    console.print(f"modpilot companion {cfg.vehicle}: "
                  f"{describe(specs) if specs else 'modules of the aircraft the vehicle reports'}"
                  f" · udp {companion.link.port}", highlight=False)

    def summary() -> dict:
        snap = companion.snapshot()
        if args.summary_json:
            from pathlib import Path

            Path(args.summary_json).write_text(json.dumps({**snap, "events": companion.events}, indent=2))
        return snap

    try:
        code = companion.run()
    except (CompanionError, TimeoutError):  # the reason is printed by main(), exit 2
        summary()
        raise
    if specs is None and companion.pilot is not None:
        console.print(f"flew {companion.aircraft}'s shipped modules: {describe(companion.pilot.specs)}",
                      highlight=False)
    snap = summary()
    console.print(f"mission {snap['phase']} ({snap['termination']}) after {snap['decisions']} decisions, "
                  f"{snap['handovers']} handover(s); decision latency median {_ms(snap['latency_ms']['median'])}",
                  highlight=False)
    return code


def _cmd_curve(args: argparse.Namespace, console: Console) -> int:
    from pathlib import Path

    from modpilot.training.plots import blocks_markdown, episode_blocks, first_sustained_success, read_episodes, score_curves

    run = Path(args.run_dir).expanduser()
    csv_path = run / "episodes.csv"
    if not csv_path.is_file():
        raise ValueError(f"{run} has no episodes.csv (expected a run folder of `modpilot train`)")
    if args.block < 1:
        raise ValueError(f"--block {args.block}: expected >= 1 episodes per row")
    if not read_episodes(csv_path):
        progress = run / "checkpoint" / "progress.json"
        steps = json.loads(progress.read_text()).get("env_steps") if progress.is_file() else None
        print(f"{run}: no episode finished yet{f' ({steps} env steps so far)' if steps is not None else ''}; "
              "nothing to tabulate or plot")
        return 0
    print(blocks_markdown(episode_blocks(csv_path, args.block)))
    first = first_sustained_success(csv_path)
    print(f"\nfirst 20 episodes with >= 90 % condition success: "
          f"{f'episodes {first - 19}-{first}' if first else 'not yet'}")
    out = score_curves({run.name: csv_path}, args.out or run / "training_curve.png", title=args.title)
    print(f"\nplot: {out}")
    return 0


def _cmd_experiment(args: argparse.Namespace, console: Console) -> int:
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
        backend = RayBackend(args.ray_address, workers=args.workers, log=log)
    else:
        backend = LocalBackend(args.workers, log=log)
    results = sweep.run(backend)
    console.print((out / "results.md").read_text(), markup=False, highlight=False, soft_wrap=True)
    console.print(f"{len(results)} runs; results, plots and runs in {out}", markup=False, highlight=False)
    return 0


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
    handlers = {"aircraft": _cmd_aircraft, "fly": _cmd_fly, "train": _cmd_train, **EVAL_COMMANDS,
                "experiment": _cmd_experiment, "ship-module": _cmd_ship, "training-curve": _cmd_curve, "sitl": _cmd_sitl,
                "companion": _cmd_companion, **GROUND_COMMANDS}
    try:
        return handlers[args.command](args, console)
    except (SitlError, ValueError, OSError, TimeoutError, RuntimeError) as exc:  # DemoError, RunFailed, ...
        make_console(stderr=True).print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        return 2


if __name__ == "__main__":
    sys.exit(main())
