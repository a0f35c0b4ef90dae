"""``modpilot train``, ``modpilot ship-module``, ``modpilot ensemble`` and ``modpilot training-curve``: a
module trained, made ready to ship, learned modules joined, and a training's progress read back.

Every option of ``train`` fills the TrainConfig field of its name (its default is the field's own);
only the budget, the missions and the defaults that depend on the mission are computed here."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rich.console import Console

from modpilot.companion.contract import FLIGHT_MODES
from modpilot.training.learners import DAGGER_GROUP, LEARNER_NAMES, LEARNER_TABLE, PPO_GROUP, SB3_OFF_POLICY
from modpilot.training.config import (CURRICULUM_COUNTS, DAGGER, DAGGER_EVAL_EVERY, DAGGER_LEARNING_RATE,
                                      DEFAULT_NOISE_SCALE, EVAL_EPISODES, EVAL_SEED, PPO, SNAPSHOTS, TASK_DEFAULTS,
                                      PpoSettings, TrainConfig, resolve_defaults)
from modpilot.training.vector import MAX_ENVS_PER_CORE
from modpilot.training.rewards import REWARD_VARIANTS

from .common import add_section, config_from, ctrl_c_says, section_from

MISSION_DEFAULTS = ("reward", "residual_over", "eval_every")  # given by the mission unless told (resolve_defaults)
PPO_NET_ARCH, PPO_ENVS = [64, 64], 16  # --algo ppo's defaults: the cheapest per env step measured (docs/training.md)
PPO_HELP = {  # --ppo-FIELD: training.config.PpoSettings
    "n_steps": "env steps per env per rollout; a rollout is N_STEPS x --envs",
    "batch_size": "minibatch of PPO's update",
    "n_epochs": "passes over each rollout",
    "gae_lambda": "GAE's lambda",
    "clip_range": "PPO's ratio clip",
    "ent_coef": "entropy bonus",
    "vf_coef": "the value loss's weight",
    "max_grad_norm": "gradient norm clip",
    "log_std_init": "the Gaussian's log-std at the start (SB3's 0 is std 1)",
    "critic_warmup_steps": "fine-tuning a student (--init-from a learned module): env steps at the start in which "
                           "only the critic learns",
    "anchor_weight": "fine-tuning a student: the weight of the squared drift from its initial action (0: none)",
    "anchor_half_life_steps": "fine-tuning a student: env steps (after the warm-up) in which the anchor's weight "
                              "halves",
    "critic_learning_rate": "fine-tuning a student: the critic's own Adam step (0: --learning-rate, the actor's)",
}


def add_parser(sub) -> None:
    _add_train(sub)
    _add_ship(sub)
    _add_ensemble(sub)
    _add_curve(sub)


def _add_train(sub) -> None:
    d = TrainConfig()
    hold = next(iter(TASK_DEFAULTS.values()))  # what the sustained missions share
    holds = " / ".join(TASK_DEFAULTS)
    bases = " / ".join(v["residual_over"] for v in TASK_DEFAULTS.values())
    t = sub.add_parser("train", help="train one module (aircraft x mission): SAC, PPO or DAgger", add_help=False,
                       usage="modpilot train --run-dir DIR [--algo NAME] [--mission MISSION] [options]",
                       description="Train one module with a learner (--algo): SB3's SAC and its siblings (the "
                       "paper's learner, one env), PPO over --envs envs at once (the learner with the most env "
                       "steps per CPU-second: docs/training.md), or DAgger (a learned module taught by a guidance "
                       "law). The options below the common ones are grouped by learner: each group names the "
                       "learner it belongs to. Resumable: run the same command again to continue a killed or "
                       "stopped run from its last checkpoint (other options are refused with the fields that "
                       "differ, unless --override; a PPO run continues exactly, as if never stopped); the budget "
                       "(--env-steps / --episodes, --wall-minutes, --cpu-minutes) is the run's total over every "
                       "session, so a resume whose budget is spent says so and trains nothing (give a larger one "
                       "to continue). Ctrl-C stops it within an env step, writes a checkpoint and the module, and "
                       "exits 130. The trained module is written to RUN_DIR/module. For the task's sustained "
                       f"missions ({', '.join(TASK_DEFAULTS)}) SAC's defaults are a residual over the guidance "
                       f"law (--residual-over baseline/pursuit-MISSION), --reward {hold['reward']}, --eval-every "
                       f"{hold['eval_every']}; --from-scratch trains plain SAC; PPO and DAgger take the reward and "
                       "evaluations alone. The paper's missions keep plain SAC.")
    t.add_argument("-h", "--help", action=LearnerHelp,
                   help="show this help and exit; after --algo NAME: the common options and NAME's own alone")
    t.add_argument("--aircraft", default=d.aircraft, help="aircraft (default: %(default)s)")
    t.add_argument("--mission", nargs="+", default=d.missions, metavar="MISSION",
                   help="mission name(s) or .toml path(s); two in a row (approach track) train one "
                   f"network on the combined mission (default: {' '.join(d.missions)})")
    t.add_argument("--run-dir", required=True, help="run folder (keep it outside the work tree, "
                   "e.g. ~/modpilot-runs/module2)")
    t.add_argument("--seed", type=int, default=d.seed, help="seed of SAC, the env's starts and noise "
                   "(default: %(default)s)")
    budget = t.add_mutually_exclusive_group()
    budget.add_argument("--env-steps", type=int, default=d.env_steps, help="budget in env steps, the run's total "
                        "over every session (default: %(default)s)")
    budget.add_argument("--episodes", type=int, default=d.episodes, help="budget in finished episodes, the run's "
                        "total (instead of --env-steps)")
    t.add_argument("--wall-minutes", type=float, default=d.wall_minutes, metavar="MIN",
                   help="also stop after MIN minutes of wall-clock time, the run's total over every session "
                   "(default: no limit)")
    t.add_argument("--cpu-minutes", type=float, default=d.cpu_minutes, metavar="MIN",
                   help="also stop after MIN minutes of the process's CPU time, user + system: a budget that "
                   "other work on the cores does not shrink. A total over the whole run, not MIN more: a resume "
                   "trains until every session together has used MIN (default: no limit)")
    t.add_argument("--override", action="store_true", default=d.override,
                   help="resume a run with options that differ from its config.json (each change is said, and "
                   "stands from the next iteration or step on); without it a resume with other options is refused "
                   "with the fields that differ. The learner, aircraft, missions, network shape, features and "
                   "flight mode (and SB3's hyperparameters, which live in its saved model) cannot change")
    t.add_argument("--reward", choices=REWARD_VARIANTS,
                   help=f"reward variant (training.rewards; default: {hold['reward']} for the sustained -hold "
                   f"missions, else {d.reward})")
    t.add_argument("--no-curriculum", dest="curriculum", action="store_false", default=d.curriculum,
                   help="train at the final goal, no start noise (default: Algorithm 2's curriculum)")
    t.add_argument("--curriculum-counts", choices=CURRICULUM_COUNTS, default=d.curriculum_counts,
                   help="what grows the curriculum's success counter N (default: %(default)s)")
    t.add_argument("--init-from", metavar="MODULE", help="start from this module's weights (training.transfer): "
                   "a run's RUN/module gives actor and critics, a shipped module (modules/paper/module1) its "
                   "actor.pt with fresh critics; the networks must be as wide as --net-arch. With --algo ppo: a "
                   "PPO module, or a learned module (a DAgger student) to fine-tune -- its network becomes the "
                   "actor, --net-arch the critic's (training.finetune; see --ppo-critic-warmup-steps, "
                   "--ppo-anchor-weight)")
    t.add_argument("--algo", choices=LEARNER_NAMES, default=None,
                   help="the learner (training.learners): " + "; ".join(f"{e.name}: {e.summary}" for e in
                                                                         LEARNER_TABLE.values())
                   + f" (default: {d.algo}). `modpilot train --algo NAME --help` shows the common options and "
                   "NAME's own alone")
    dagger = t.add_argument_group(DAGGER_GROUP)
    dagger.add_argument("--teacher", metavar="MODULE", help="the module whose actions label the student's states "
                        "(default: the guidance law of the mission's kind in the module's flight mode, "
                        "baseline/pursuit-track or baseline/pursuit-track-stabilised, ...-approach...)")
    dagger.add_argument("--dagger-episodes", type=int, default=d.dagger_episodes,
                        help="flights per iteration (default: %(default)s)")
    dagger.add_argument("--dagger-beta", type=float, default=d.dagger_beta,
                        help="the teacher flies a flight with probability BETA ** iteration (default: %(default)s)")
    dagger.add_argument("--dagger-gradient-steps", type=int, default=d.dagger_gradient_steps,
                        help="supervised Adam steps per iteration over the aggregated data (default: %(default)s)")
    dagger.add_argument("--dagger-epochs", type=float, default=d.dagger_epochs, metavar="E",
                        help="at least E passes over the aggregated data per iteration, so the fit grows with the "
                        "data set (Adam steps = max(--dagger-gradient-steps, E x samples / batch); default: "
                        "%(default)s = the steps alone)")
    dagger.add_argument("--dagger-mirror", action="store_true", default=d.dagger_mirror,
                        help="add the left-right mirror image of every labelled state to the data (the features' "
                        "signs of companion.features.LATERAL, roll and rudder reversed): the task is symmetric, "
                        "so a left turn teaches the right one (for left-right symmetric aircraft and teachers)")
    dagger.add_argument("--teacher-tracking-s", type=float, default=d.teacher_tracking_s, metavar="S",
                        help="the teacher's control loops follow the student's flown actions with this anti-windup "
                        "time constant (default: at once)")
    dagger.add_argument("--features", default=d.features, help="the network's input, a feature set of "
                        "companion.features (default: %(default)s)")
    t.add_argument("--flight-mode", default=d.flight_mode, choices=FLIGHT_MODES,
                   help="--algo dagger and ppo: the vehicle mode the module flies in (default: %(default)s)")
    dagger.add_argument("--link", nargs="+", default=d.link, metavar="FAMILY", help="train and evaluate over a "
                        "degraded link: link families (a shipped name -- gentle, degraded: training/links/ -- a TOML "
                        "file with a [link] table, or its JSON), one drawn per flight with equal odds (default: "
                        "perfect telemetry)")
    t.add_argument("--scenario", default=d.scenario, metavar="FAMILY",
                   help="--algo dagger and ppo: the scenario family training and its evaluations draw from, "
                   "a name of sitl/scenarios "
                   "(e.g. track-any-rough, approach-any-rough: the families in rough air) or a file (default: "
                   "the mission's own)")
    dagger.add_argument("--privileged-teacher", action="store_true", default=d.privileged_teacher,
                        help="with --link: the teacher labels from the true state, the student sees only the link "
                        "(teacher-student distillation)")
    dagger.add_argument("--jump-start", type=float, default=d.jump_start_s, metavar="S", dest="jump_start_s",
                        help="Jump-Start RL's guide: the teacher flies the first U(0, H) seconds of each student "
                        "flight, H starting at S and halved each time an evaluation holds (within 2 flights of 50 of "
                        "the best so far), so the student flies more of each flight as it proves itself (default: 0 = "
                        "no guide)")
    dagger.add_argument("--sac-weight", type=float, default=d.sac_weight, metavar="W",
                        help="reinforcement learning on top (training.dagger_sac): two critics learn the task's reward "
                        "from every flight (the teacher's flights half of each batch, the critics warmed up "
                        "--critic-warmup-steps before the actor moves) and the actor's loss is the label error + W x "
                        "SAC's actor objective normalised by |Q| (TD3+BC's form); the student explores on its "
                        "training flights (default: 0 = DAgger alone)")
    dagger.add_argument("--range-curriculum", type=float, default=d.range_curriculum, metavar="R",
                        help="a curriculum over the family's ranges: training flights draw the wind, turbulence, gusts "
                        "and the target's turn and climb rates from the gentlest share R of each range, R more each "
                        "time an evaluation holds (within 2 flights of 50 of the best), until the whole family "
                        "(training.range_curriculum); the evaluations fly the whole family (default: 0 = the whole "
                        "family from the start)")
    dagger.add_argument("--action-repeat", type=int, default=d.action_repeat, metavar="N",
                        help="the decision period: the student's network decides every N agent steps (N x 0.2 s) "
                        "and its action is held in between, in training and in the shipped module (its contract's "
                        "action_repeat); the estimation still sees every step and the teacher labels every state "
                        "(default: %(default)s)")
    t.add_argument("--envs", type=int, default=None, metavar="N",
                   help=f"--algo ppo and the off-policy learners (sac, ...): envs stepped together, in --workers "
                   f"processes (1 to {MAX_ENVS_PER_CORE} per core; training.vector); SAC stores N transitions per "
                   f"vector step, so its update frequency counts vector steps of N transitions each "
                   f"(default: {PPO_ENVS} for ppo, 1 otherwise)")
    t.add_argument("--workers", type=int, default=d.workers, metavar="N",
                   help="--algo ppo and SAC with --envs: processes that step the --envs envs (each its share, "
                   "batched); --algo "
                   "dagger: processes that fly each iteration's flights and each evaluation's: the same flights "
                   "and numbers as one process, in less wall time; the run's CPU-minutes (--cpu-minutes, the "
                   "card) count the workers' CPU too; not with --sac-weight (default: %(default)s)")
    dagger.add_argument("--critic-warmup-steps", type=int, default=d.critic_warmup_steps, metavar="STEPS",
                        help="--sac-weight (and --imitate): critic updates with the actor held still, after the "
                        "first cloning fit (default: %(default)s)")
    ppo = t.add_argument_group(PPO_GROUP)
    ppo.add_argument("--worker-backend", choices=("local", "ray"), default=d.worker_backend,
                     help="where the --workers run: local processes, or Ray actors (one CPU each) on a "
                     "cluster (--ray-address; docs/cluster.md) (default: %(default)s)")
    ppo.add_argument("--ray-address", default=d.ray_address, metavar="HOST:PORT",
                     help="--worker-backend ray: the cluster to join (default: a private one on the local machine, "
                     "loopback only)")
    add_section(ppo, "ppo", PpoSettings, PPO_HELP)
    sac = t.add_argument_group(SB3_OFF_POLICY)
    learner = sac.add_mutually_exclusive_group()
    learner.add_argument("--residual-over", metavar="MODULE", help="train a residual module: SAC learns a "
                         f"correction added to this module's command (companion.residual; default: {bases} for "
                         f"{holds}, none otherwise)")
    learner.add_argument("--from-scratch", action="store_true", help="no residual base even for a -hold mission: "
                         "the network alone flies (plain SAC)")
    sac.add_argument("--residual-scale", type=float, nargs=4, default=d.residual_scale,
                     metavar=("SX", "SY", "TAU", "RHO"),
                     help="--residual-over: the correction's authority per axis (default: %(default)s)")
    t.add_argument("--sensor-mix", action="store_true", default=d.sensor_mix,
                     help="SAC and PPO: train on telemetry drawn per episode (training.sensing.SensorFamily): perfect or 1-3 "
                     "agent steps late, half the episodes with GNSS/ADS-B-grade noise x U(0, 1.5); the "
                     "evaluations during training stay on perfect telemetry")
    sac.add_argument("--imitate", metavar="MODULE", help="learn from this module first (e.g. the guidance baseline "
                     "modules/baseline/pursuit-track): its flights fill the replay buffer and the actor clones it")
    sac.add_argument("--demo-episodes", type=int, default=d.demo_episodes,
                     help="--imitate: the teacher's flights (default: %(default)s)")
    t.add_argument("--eval-every", type=int, metavar="STEPS",
                   help="evaluate deterministically every STEPS env steps on fixed seeds; keeps RUN/best/ "
                   f"(default: {hold['eval_every']} for the -hold missions, {DAGGER_EVAL_EVERY} with --algo "
                   f"dagger, else {d.eval_every} = never)")
    t.add_argument("--eval-episodes", type=int, default=d.eval_episodes, help="flights per evaluation "
                   "(default: %(default)s)")
    t.add_argument("--stop-at", type=float, default=d.stop_at, metavar="SHARE", help="stop once an evaluation's "
                   "success reaches SHARE, e.g. 0.95 (needs --eval-every)")
    sac.add_argument("--ent-coef", default=d.ent_coef, help="SAC's entropy coefficient: auto, auto_0.05 (auto from "
                     "0.05: for --imitate) or a number (default: %(default)s)")
    t.add_argument("--net-arch", type=int, nargs="+", default=None,
                   help=f"hidden layer widths of actor and critics (default: {' '.join(map(str, d.net_arch))}; "
                   f"--algo ppo: {' '.join(map(str, PPO_NET_ARCH))}, measured the cheapest per env step: "
                   "docs/training.md)")
    sac.add_argument("--train-freq", type=int, default=d.train_freq,
                     help="env steps between SAC updates (default: %(default)s)")
    sac.add_argument("--gradient-steps", type=int, default=d.gradient_steps,
                     help="gradient steps per update (default: %(default)s)")
    sac.add_argument("--batch-size", type=int, default=d.batch_size, help="minibatch size (default: %(default)s)")
    t.add_argument("--learning-rate", type=float,
                   help=f"Adam step size of actor and critics (default: {d.learning_rate}; --algo dagger: the "
                   f"network's, {DAGGER_LEARNING_RATE})")
    sac.add_argument("--learning-starts", type=int, default=d.learning_starts,
                     help="env steps of random actions before learning (default: %(default)s)")
    sac.add_argument("--buffer-size", type=int, default=d.buffer_size, help="replay buffer capacity "
                     "(default: %(default)s)")
    t.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every, metavar="STEPS",
                   help="save model, replay buffer and curriculum every STEPS env steps (--algo ppo: at every "
                   "rollout boundary, whatever STEPS); a killed run resumes "
                   "from the last (default: %(default)s)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines (the evaluations "
                   "and the summary are still said; piped output gets plain lines anyway)")
    t.set_defaults(run=run_train)


class LearnerHelp(argparse._HelpAction):
    """``--help``: every option; after ``--algo NAME``, the common options and NAME's group alone (the other
    learners' groups hidden)."""

    def __call__(self, parser, namespace, values, option_string=None):
        algo = getattr(namespace, "algo", None)
        if algo is not None:
            keep = LEARNER_TABLE[algo].help_group
            others = {e.help_group for e in LEARNER_TABLE.values()} - {keep}
            for group in parser._action_groups:
                if group.title in others:
                    for action in group._group_actions:
                        action.help = argparse.SUPPRESS
        parser.print_help()
        parser.exit()


def train_config(args: argparse.Namespace, console: Console) -> TrainConfig:
    """The run's TrainConfig from the options: each field by its name, the budget, the missions and
    the mission's defaults (said, not hidden: the run's config.json and card hold them too)."""
    args.algo = args.algo or TrainConfig.algo  # None: not given (--help shows every learner's options)
    dagger, ppo = args.algo == DAGGER, args.algo == PPO
    chosen, taken = resolve_defaults(
        list(args.mission), {name: getattr(args, name) for name in MISSION_DEFAULTS},
        own_start=bool(args.from_scratch or args.imitate or args.init_from or dagger or ppo))
    if dagger and args.eval_every is None:
        chosen["eval_every"] = taken["eval_every"] = DAGGER_EVAL_EVERY
    if ppo and args.curriculum:  # the family draws its difficulty per flight; the counter would live in each worker
        args.curriculum = False
        taken["curriculum"] = "off"
    if ppo and args.net_arch is None:
        args.net_arch = taken["net_arch"] = PPO_NET_ARCH
    if ppo and args.envs is None:
        args.envs = taken["envs"] = PPO_ENVS
    if args.net_arch is None:
        args.net_arch = TrainConfig().net_arch
    if args.envs is None:
        args.envs = TrainConfig.envs
    if taken:
        console.print("defaults for " + " ".join(args.mission) + ": " + ", ".join(
            "--no-curriculum" if k == "curriculum" else f"--{k.replace('_', '-')} "
            + (" ".join(map(str, v)) if isinstance(v, list) else str(v)) for k, v in taken.items()),
            markup=False, highlight=False)
    return config_from(
        TrainConfig, args, **chosen, missions=list(args.mission), env_steps=None if args.episodes else args.env_steps,
        learning_rate=args.learning_rate or (DAGGER_LEARNING_RATE if dagger else TrainConfig.learning_rate),
        residual_scale=list(args.residual_scale),
        ppo=section_from(PpoSettings, args, "ppo"))


# Ctrl-C outside the training loop (set-up, imitation); inside it, the loop stops and says so
@ctrl_c_says("before training began or after it ended: a resumed run's checkpoint stands, a new run leaves "
             "no folder")
def run_train(args: argparse.Namespace, console: Console) -> int:
    from modpilot.progress import INTERRUPTED_EXIT, TrainingProgress, quick_exit
    from modpilot.training.learners import runner

    cfg = train_config(args, console)
    command = "modpilot " + " ".join(sys.argv[1:])

    def line(text: str) -> None:
        console.print(text, markup=False, highlight=False, soft_wrap=True)

    display = None if args.no_progress else TrainingProgress(f"training {Path(cfg.run_dir).name}")
    outcome = runner(cfg.algo)(cfg, command, log=line, display=display)  # training.learners: one interface
    if outcome.interrupted:  # its one line is said
        quick_exit()
        return INTERRUPTED_EXIT
    if outcome.module is not None and getattr(outcome, "written", True):
        best = outcome.best
        line(f"module written to {outcome.module}" + (f"; the best evaluated policy: {best}" if best else ""))
    return 0


def _add_ship(sub) -> None:
    sh = sub.add_parser("ship-module", help="make a trained module ready to ship: actor, card, evaluation",
                        description="From RUN_DIR (a modpilot train run) write OUT: module.json, actor.pt "
                        "(the actor alone), episodes.csv, training_curve.png, eval.json (modpilot eval on seeded "
                        "noisy starts) and MODEL_CARD.md. Replay buffers and checkpoints stay in RUN_DIR.")
    sh.add_argument("run_dir", metavar="RUN_DIR",
                    help="a run folder of `modpilot train` (its module/ and episodes.csv)")
    sh.add_argument("out", metavar="OUT", help="e.g. modules/paper/module1")
    sh.add_argument("--title", default="", help="one line for the card, e.g. 'type 1, approach'")
    sh.add_argument("--episodes", type=int, default=EVAL_EPISODES, help="evaluation episodes (default: %(default)s)")
    sh.add_argument("--seed", type=int, default=EVAL_SEED, help="first evaluation seed (default: %(default)s)")
    sh.add_argument("--noise", type=float, default=DEFAULT_NOISE_SCALE,
                    help="start-noise scale N (default: %(default)s)")
    sh.add_argument("--notes", metavar="FILE", help="Markdown appended to the card under 'Notes'")
    sh.add_argument("--snapshot", default=SNAPSHOTS[0], metavar="{module,best,iterates/evalN}",
                    help="RUN_DIR/module (the run's last state), RUN_DIR/best (its best evaluation during training, "
                    "--eval-every) or a DAgger run's evaluated iterate RUN_DIR/iterates/evalN (e.g. one picked "
                    "on other seeds by modpilot suite) (default: %(default)s)")
    sh.add_argument("--suite", metavar="DIR", help="a `modpilot suite --out` folder: its table and picture go into "
                    "the card")
    sh.set_defaults(run=run_ship)


def run_ship(args: argparse.Namespace, console: Console) -> int:
    from modpilot.progress import episode_progress
    from modpilot.training.ship import ship_module

    notes = Path(args.notes).read_text() if args.notes else ""
    with episode_progress(args.episodes, f"evaluating {Path(args.out).name}") as on_episode:
        out = ship_module(args.run_dir, args.out, title=args.title, episodes=args.episodes, seed=args.seed,
                          noise_scale=args.noise, notes=notes, on_episode=on_episode, snapshot=args.snapshot,
                          suite_dir=args.suite)
    console.print(f"shipped {out}: {', '.join(sorted(p.name for p in out.iterdir()))}", highlight=False)
    return 0


def _add_ensemble(sub) -> None:
    e = sub.add_parser("ensemble", help="join learned modules into one that flies the mean of their actions",
                       description="Write OUT: a learned module whose network.pt holds the networks of MODULE... "
                       "(learned modules of one aircraft, mission, flight mode and feature set: e.g. a DAgger run's "
                       "RUN/iterates/evalN, or the best/ of runs of other seeds). Each decision is the mean of the "
                       "members' actions. The card lists the members and their training cost, summed.")
    e.add_argument("out", metavar="OUT", help="the ensemble's folder, e.g. modules/learned/type2-track")
    e.add_argument("members", metavar="MODULE", nargs="+", help="learned module folders (at least 2)")
    e.add_argument("--title", default="", help="one line for the card")
    e.set_defaults(run=run_ensemble)


def run_ensemble(args: argparse.Namespace, console: Console) -> int:
    from modpilot.training.ensemble import make_ensemble

    out = make_ensemble(args.members, args.out, title=args.title)
    console.print(f"wrote {out}: an ensemble of {len(args.members)} networks "
                  f"({', '.join(sorted(p.name for p in out.iterdir()))})", highlight=False)
    return 0


def _add_curve(sub) -> None:
    c = sub.add_parser("training-curve", help="a training run's progress: table and plot",
                       description="Read RUN_DIR/episodes.csv and print the training progress in blocks "
                       "of episodes (success rates, scores, terminations, curriculum) as Markdown; "
                       "write the score curve as a PNG.")
    c.add_argument("run_dir", metavar="RUN_DIR", help="a run folder of `modpilot train` (its episodes.csv)")
    c.add_argument("more_runs", nargs="*", metavar="RUN_DIR", help="--evaluations: more runs, on one plot")
    c.add_argument("--evaluations", action="store_true",
                   help="the runs' deterministic evaluations (RUN_DIR/evaluations.csv) instead: success against "
                   "CPU-hours, one line per run, and their rows as one Markdown table -- how learners compare")
    c.add_argument("--labels", nargs="+", metavar="LABEL", help="--evaluations: a label per run (default: folder names)")
    c.add_argument("--baseline", nargs=2, metavar=("LABEL", "SUCCESS"),
                   help="--evaluations: a level line, e.g. the guidance law's success on the same seeds (0-1)")
    c.add_argument("--block", type=int, default=25, help="episodes per row (default: %(default)s)")
    c.add_argument("--out", help="PNG path (default: RUN_DIR/training_curve.png)")
    c.add_argument("--title", default="", help="plot title")
    c.set_defaults(run=run_curve)


def _evaluation_curves(args: argparse.Namespace, runs: list[Path]) -> int:
    from modpilot.training.plots import evaluation_curves, evaluations_markdown

    labels = args.labels or [r.name for r in runs]
    if len(labels) != len(runs):
        raise ValueError(f"--labels: {len(labels)} label(s) for {len(runs)} run(s)")
    for r in runs:
        if not (r / "evaluations.csv").is_file():
            raise ValueError(f"{r} has no evaluations.csv (a run of `modpilot train` with --eval-every)")
    baseline = None
    if args.baseline:
        try:
            baseline = (args.baseline[0], float(args.baseline[1]))
        except ValueError:
            raise ValueError(f"--baseline {args.baseline[1]!r}: expected a success share 0-1") from None
    named = dict(zip(labels, runs))
    print(evaluations_markdown(named))
    out = Path(args.out) if args.out else runs[0] / "evaluation_curves.png"
    print(f"\nplot: {evaluation_curves(named, out, args.title, baseline)}")
    return 0


def run_curve(args: argparse.Namespace, console: Console) -> int:
    from modpilot.training.plots import (blocks_markdown, episode_blocks, first_sustained_success, read_episodes,
                                         score_curves)

    run = Path(args.run_dir).expanduser()
    if args.evaluations:
        return _evaluation_curves(args, [run] + [Path(r).expanduser() for r in args.more_runs])
    if args.more_runs:
        raise ValueError("several runs: give --evaluations (their evaluation curves on one plot)")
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
