"""Train one module (aircraft x mission) with SB3 SAC: resumable, logged, budgeted.

A run folder holds::

    config.json          the TrainConfig of the run
    episodes.csv         one row per finished training episode
    tb/                  TensorBoard logs (SB3 logger: rollout/, train/, curriculum/)
    checkpoint/          model.zip, replay_buffer.pkl, curriculum.json, progress.json
    evaluations.csv      deterministic evaluations on fixed seeds (--eval-every; training.eval_callback)
    best/                the best evaluated policy: model.zip + actor.pt + module.json + evaluation.json
    module/              the trained module at the end: model.zip + module.json (contract)

Ctrl-C (SIGINT) or SIGTERM stops a run cleanly within an env step (an evaluation in flight is
dropped): a last checkpoint and the module are written. Starting the same command again resumes
from ``checkpoint/`` (model, replay buffer, curriculum state, episode count; the CSV is cut back
to the checkpoint), also after a hard kill, which loses at most ``checkpoint_every`` env steps.
Checkpoint files are written to a temporary name and renamed, so a kill mid-write never
leaves a broken checkpoint behind. A run that fails before its first step (a bad option, a
source module that cannot be transferred: ``training.transfer``) leaves no folder behind.
The budget counts the whole run, every session together (``training.budget``): a resumed run
whose budget is spent does nothing, writes nothing and says how to give it more.

What a run says (through ``log``): the evaluations as they start and end, and at the end why it
stopped, its steps, episodes and CPU-minutes, its last and best evaluation and the command to
evaluate or ship it; its progress towards the limit that stops it goes to ``display``
(``training.budget.PlainProgress``: lines; ``modpilot.progress.TrainingProgress``: a bar).
The callbacks (episode log, checkpoint, signals, progress) are in ``training.train_callbacks``.
"""
from __future__ import annotations

import functools
import hashlib
import json
import shlex
import shutil
import sys
from contextlib import nullcontext
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.monitor import Monitor

from modpilot.companion.actor import ACTOR_FILE, export_actor
from modpilot.companion.learned import NETWORK_FILE
from modpilot.companion.missions import load_mission

from .algorithms import PLAIN_ACTOR, algorithm_class, constructor_kwargs
from .budget import PlainProgress, Spent, count, minutes, nothing_left, stop_reason
from .config import PPO, TrainConfig, resume_changes
from .curriculum import Algorithm2, CurriculumCallback
from .env import MissionEnv
from .eval_callback import EvalCallback, read_evaluations
from .modules import MODEL_FILE, Contract, ModuleError, write_contract
from .residual_env import ResidualEnv, finish_residual_module, residual_pilot
from .sensing import SensorFamily
from .train_callbacks import EPISODE_FIELDS, BudgetProgress, Checkpoint, EpisodeLog, SignalStop, StopOnSignal
from .transfer import check_source, transfer_weights
from .vector import RolloutWorkerDied, make_vec_env


def _missions_digest(missions: list[str]) -> str:
    """sha256 over the mission files' contents: a resumed run must train on the same rewards."""
    digest = hashlib.sha256()
    for m in missions:
        digest.update(Path(load_mission(m).source).read_bytes())
    return digest.hexdigest()


def _truncate_csv(path: Path, episodes: int) -> None:
    """Keep the header and the first ``episodes`` rows (those the checkpoint knows of)."""
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[: 1 + episodes]))


@dataclass(frozen=True)
class TrainOutcome:
    """What one call of :func:`run_training` did."""

    module: Path  # RUN/module
    stop_reason: str  # why training stopped: a limit spent, --stop-at reached, a signal
    signal: str | None  # "SIGINT" / "SIGTERM" when a signal stopped it (the checkpoint and module are written)
    trained: bool  # False: the budget was spent before this session; nothing was trained
    written: bool  # RUN/module was written in this session
    spent: Spent  # the run's totals, every session together
    session: Spent  # this session's part of them
    evaluations: tuple[dict, ...] = ()  # RUN/evaluations.csv

    @property
    def interrupted(self) -> bool:
        """Ctrl-C stopped it (its one line is said; the checkpoint and the module are written)."""
        return self.signal == "SIGINT"

    @property
    def best(self) -> Path | None:
        """RUN/best, the best evaluated policy, when an evaluation wrote one."""
        best = self.module.parent / "best"
        return best if (best / "module.json").is_file() else None


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def train(cfg: TrainConfig, command: str = "", progress_bar: bool = True, *, log=None, display=None) -> Path:
    """Run (or resume) training; returns the module folder. ``progress_bar``: without a ``display``,
    plain progress lines through ``log`` (default: stderr). :func:`run_training` says what happened."""
    log = log or _stderr
    if display is None and progress_bar:
        display = PlainProgress(log)
    return run_training(cfg, command, log=log, display=display).module


def run_training(cfg: TrainConfig, command: str = "", *, log=None, display=None) -> TrainOutcome:
    """Run (or resume) training until a limit of the budget, ``--stop-at`` or a signal stops it;
    say why and what came of it through ``log`` (default: stderr)."""
    log = log or _stderr
    cfg.validate()
    _require_modules(cfg)
    torch.set_num_threads(cfg.torch_threads)
    run = Path(cfg.run_dir).expanduser()
    ckpt = run / "checkpoint"
    resuming = (ckpt / "progress.json").exists()
    saved = _saved_config(run, cfg, log) if resuming else None
    if resuming:
        idle = _nothing_to_do(cfg, run, ckpt, log)
        if idle is not None:
            return idle
    # before anything is written (a PPO run starts from a PPO module's model.zip: checked by cfg.validate)
    source = check_source(cfg) if cfg.init_from and not resuming and cfg.algo != PPO else None
    created = not run.exists()
    run.mkdir(parents=True, exist_ok=True)
    try:
        env, model, algorithm, progress = _set_up(cfg, run, ckpt, resuming, source, saved)
    except BaseException:
        if created:  # a run that never started leaves no folder behind (a bare config.json misleads)
            shutil.rmtree(run, ignore_errors=True)
        raise
    start = Spent.of(progress)
    worker_cpu = None
    if cfg.algo == PPO or cfg.envs > 1:
        from .ppo import WorkerCpu

        worker_cpu = WorkerCpu(env)  # the run's CPU counts its rollout workers' too
    episodes = EpisodeLog(run / "episodes.csv", progress["episodes"], algorithm, cfg.episodes, progress["wall_s"],
                          None if cfg.wall_minutes is None else cfg.wall_minutes * 60.0, cpu_offset_s=start.cpu_s,
                          max_cpu_s=None if cfg.cpu_minutes is None else cfg.cpu_minutes * 60.0, extra_cpu_s=worker_cpu)
    contract = _contract(cfg, command)
    stop = SignalStop()
    evaluator = _evaluator(cfg, run, episodes, contract, log, display, stop) if cfg.eval_every else None
    budget = cfg.env_steps if cfg.episodes is None else 10**12  # episodes: the log stops it
    remaining = max(0, budget - progress["env_steps"]) if cfg.episodes is None else budget
    trained = bool(remaining) and (cfg.episodes is None or progress["episodes"] < cfg.episodes)
    with stop:  # from here until the module is written, a signal asks training to stop (and no more)
        try:
            if trained:
                callbacks = _callbacks(cfg, ckpt, episodes, algorithm, stop, evaluator, display)
                with display if display is not None else nullcontext():
                    model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=False,
                                reset_num_timesteps=not resuming, tb_log_name=cfg.algo)
        except RolloutWorkerDied as exc:
            env.close()
            raise RolloutWorkerDied(f"{exc}; the run's last checkpoint stands: run the same command to resume "
                                    "from it") from None
        except BaseException:
            env.close()  # worker processes end with the run
            raise
        final = Spent.of(json.loads((ckpt / "progress.json").read_text())) if (ckpt / "progress.json").exists() \
            else start
        module = _write_module(cfg, run, model, contract, final)
    env.close()
    outcome = TrainOutcome(module, _why_stopped(cfg, final, stop, evaluator, trained), stop.received, trained, True,
                           final, _minus(final, start), tuple(read_evaluations(run / "evaluations.csv")))
    for line in summary(outcome, run):
        log(line)
    return outcome


def _callbacks(cfg: TrainConfig, ckpt: Path, episodes: EpisodeLog, algorithm: Algorithm2 | None, stop: SignalStop,
               evaluator: EvalCallback | None, display) -> CallbackList:
    if cfg.algo == PPO:  # at rollout boundaries, where a resume continues exactly (training.ppo)
        from .ppo import RolloutCheckpoint

        checkpoint = RolloutCheckpoint(ckpt, lambda folder, steps: _save_progress(folder, steps, episodes))
    else:
        checkpoint = Checkpoint(ckpt, cfg.checkpoint_every, episodes, algorithm)
    return CallbackList([StopOnSignal(stop), episodes, checkpoint]
                        + ([CurriculumCallback(algorithm)] if algorithm else [])
                        + ([BudgetProgress(cfg, episodes, display)] if display is not None else [])  # bar first
                        + ([evaluator] if evaluator else []))


def _why_stopped(cfg: TrainConfig, final: Spent, stop: SignalStop, evaluator: EvalCallback | None,
                 trained: bool) -> str:
    if stop.received:
        return "interrupted (Ctrl-C)" if stop.received == "SIGINT" else f"stopped by {stop.received}"
    if evaluator is not None and evaluator.reached:
        return f"--stop-at {cfg.stop_at:g} reached ({evaluator.best:.0%})"
    if not trained:  # spent before this session; its module is written from the checkpoint now
        return nothing_left(cfg, final) or "nothing to train"
    return stop_reason(cfg, final) or "training ended"


def _require_modules(cfg: TrainConfig) -> None:
    """A module option naming no folder and no shipped module: the error with its did-you-mean
    (``companion.contract.resolve_module``, as ``modpilot eval`` gives it)."""
    from modpilot.companion.contract import resolve_module

    for name in ("init_from", "imitate", "residual_over"):
        value = getattr(cfg, name)
        if value and not Path(value).expanduser().exists():
            try:
                resolve_module(value)
            except ModuleError as exc:
                raise ModuleError(f"--{name.replace('_', '-')}: {exc}") from None


def _saved_config(run: Path, cfg: TrainConfig, log=None) -> dict:
    """The run's config.json, refused when it differs from ``cfg`` in more than the budget (unless
    ``cfg.override`` allows the change: config.resume_changes)."""
    try:
        saved = json.loads((run / "config.json").read_text())
    except (OSError, ValueError) as exc:
        raise ModuleError(f"corrupt run config {run / 'config.json'}: {exc}") from exc
    changes = resume_changes(run, saved, asdict(cfg), cfg.override)
    if changes:
        (log or _stderr)(f"--override: {', '.join(changes)}")
    return saved


def _read_progress(ckpt: Path) -> dict:
    try:
        return json.loads((ckpt / "progress.json").read_text())
    except (OSError, ValueError) as exc:
        raise ModuleError(f"corrupt checkpoint in {ckpt}: {type(exc).__name__}: {exc}. Nothing was changed; "
                          "move the folder aside to start afresh, or restore the checkpoint") from exc


def _nothing_to_do(cfg: TrainConfig, run: Path, ckpt: Path, log) -> TrainOutcome | None:
    """A resumed run whose budget was spent before this session, with its module written: said in
    one line (and the summary), nothing loaded, nothing written. None when there is work to do."""
    progress = _read_progress(ckpt)
    spent = Spent.of(progress)
    evaluations = read_evaluations(run / "evaluations.csv")
    best = max((float(r["success"]) for r in evaluations), default=None)
    reason = nothing_left(cfg, spent, best)
    module = run / "module"
    if reason is None or _module_steps(module) != spent.env_steps:
        return None  # budget left, or a module to write from the checkpoint (a kill before it was)
    outcome = TrainOutcome(module, reason, None, False, False, spent, Spent(0, 0, 0.0, 0.0), tuple(evaluations))
    for line in summary(outcome, run):
        log(line)
    return outcome


def _module_steps(module: Path) -> int | None:
    try:
        return int(json.loads((module / "module.json").read_text())["env_steps"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _minus(total: Spent, before: Spent) -> Spent:
    return Spent(total.env_steps - before.env_steps, total.episodes - before.episodes,
                 total.wall_s - before.wall_s, total.cpu_s - before.cpu_s)


def _contract(cfg: TrainConfig, command: str) -> dict:
    student = {"features": cfg.features} if cfg.fine_tunes_student else {}  # a learned module again
    return dict(kind=cfg.kind, algo=cfg.algo, aircraft=cfg.aircraft,
                missions=list(cfg.missions), reward=cfg.reward, command=command or shlex.join(sys.argv),
                seed=cfg.seed, init_from=cfg.init_from or cfg.imitate, hyperparameters=_hyperparameters(cfg),
                flight_mode=cfg.flight_mode if cfg.algo == PPO else "manual", **student)


def _evaluator(cfg: TrainConfig, run: Path, episodes: EpisodeLog, contract: dict, log, display,
               stop: SignalStop) -> EvalCallback:
    hooks = {}
    if cfg.residual_over:
        hooks = dict(pilot_of=lambda model: residual_pilot(model, cfg.residual_over, cfg.residual_scale),
                     finish_module=lambda folder: finish_residual_module(folder, cfg.residual_over, cfg.residual_scale))
    if cfg.algo == PPO:  # over the family it trains on, in its flight mode
        hooks.update(scenario=cfg.scenario, flight_mode=cfg.flight_mode)
    if cfg.fine_tunes_student:  # flown as it will fly: the exported network over its features
        from .finetune import student_pilot

        hooks.update(pilot_of=lambda model: student_pilot(model, Contract(**contract)))
    return EvalCallback(run, cfg.aircraft, list(cfg.missions), cfg.reward, every_steps=cfg.eval_every,
                        episodes=cfg.eval_episodes, stop_at=cfg.stop_at, wall_s=episodes.wall_s, cpu_s=episodes.cpu_s,
                        contract=contract, log=log, display=display, should_stop=lambda: stop.requested, **hooks)


def _write_module(cfg: TrainConfig, run: Path, model, contract: dict, final: Spent) -> Path:
    module = run / "module"
    module.mkdir(exist_ok=True)
    model.save(module / MODEL_FILE)
    if cfg.fine_tunes_student:  # a learned module: its network over its features (training.finetune)
        model.policy.export(module / NETWORK_FILE, cfg.features)
    elif PLAIN_ACTOR[cfg.algo]:
        export_actor(model, module / ACTOR_FILE)
    write_contract(module, Contract(**contract, env_steps=final.env_steps, episodes=final.episodes,
                                    wall_time_s=round(final.wall_s, 1)))
    if cfg.residual_over:
        finish_residual_module(module, cfg.residual_over, cfg.residual_scale)
    return module


def summary(outcome: TrainOutcome, run: Path) -> list[str]:
    """What a session did, in ``training.dagger``'s words: why it stopped, the run's figures, its
    evaluations and the next command. Ctrl-C: one line."""
    s = outcome.spent
    figures = f"{count(s.env_steps, 'env step')}, {count(s.episodes, 'episode')}, {minutes(s.cpu_s / 60.0)} CPU-minutes"
    if outcome.signal == "SIGINT":
        return [f"interrupted: {figures}; the checkpoint and {outcome.module} are written -- run the same command "
                "to resume"]
    if not outcome.trained:
        return [f"stopped: {outcome.stop_reason}", f"  {figures}; {_evaluations_text(outcome.evaluations)}",
                _next_text(outcome, run)]
    session = outcome.session
    return [f"stopped: {outcome.stop_reason}",
            f"  {figures} (this session: {count(session.env_steps, 'env step')}, {count(session.episodes, 'episode')}, "
            f"{minutes(session.cpu_s / 60.0)} CPU-minutes); {_evaluations_text(outcome.evaluations)}",
            _next_text(outcome, run)]


def _evaluations_text(evaluations: tuple[dict, ...]) -> str:
    if not evaluations:
        return "no evaluations (--eval-every 0)"
    last = evaluations[-1]
    best = max(evaluations, key=lambda r: float(r["success"]))  # the first of the best: the one in best/
    return (f"last evaluation {float(last['success']):.0%} (evaluation {last['evaluation']} at "
            f"{int(last['env_steps']):,} env steps), best {float(best['success']):.0%} (evaluation "
            f"{best['evaluation']}, {minutes(float(best.get('process_cpu_minutes') or 0))} CPU-min)")


def _next_text(outcome: TrainOutcome, run: Path) -> str:
    best = run / "best"
    if outcome.evaluations and (best / "module.json").is_file():
        return (f"  next: modpilot eval {best} --episodes 50, or modpilot ship-module {run} OUT --snapshot best "
                f"(the last state: modpilot eval {outcome.module})")
    return f"  next: modpilot eval {outcome.module} --episodes 50, or modpilot ship-module {run} OUT"


def _set_up(cfg: TrainConfig, run: Path, ckpt: Path, resuming: bool, source, saved: dict | None):
    """config.json, the env and the model (new, transferred, imitated or resumed from the checkpoint);
    where it starts from is said on stderr, before the run's own lines."""
    missions_sha = _missions_digest(cfg.missions)
    if resuming and saved.get("missions_sha256", missions_sha) != missions_sha:
        raise ValueError(f"the mission file(s) {cfg.missions} changed since {run} started (their rewards "
                         "or conditions differ): resume with the files the run began with, or start a new run")
    (run / "config.json").write_text(json.dumps({**asdict(cfg), "missions_sha256": missions_sha}, indent=2))

    if cfg.algo == PPO:
        return _set_up_ppo(cfg, run, ckpt, resuming)
    mission_last = load_mission(cfg.missions[-1])
    algorithm = None
    progress = {"env_steps": 0, "episodes": 0, "wall_s": 0.0, "cpu_s": 0.0}
    if cfg.curriculum:
        state = Algorithm2.load_state(ckpt / "curriculum.json") if resuming else None
        algorithm = Algorithm2(mission_last.curriculum, state, counts=cfg.curriculum_counts)
    if cfg.envs > 1:  # N envs at once (training.vector), env i's first flight seeded seed + i
        env = make_vec_env(functools.partial(off_policy_env, cfg.aircraft, tuple(cfg.missions), cfg.reward, cfg.gamma,
                                             cfg.sensor_mix, cfg.residual_over, tuple(cfg.residual_scale)),
                           cfg.envs, cfg.workers)
        env.seed(cfg.seed)
    else:
        env = off_policy_env(cfg.aircraft, tuple(cfg.missions), cfg.reward, cfg.gamma, cfg.sensor_mix,
                             cfg.residual_over, tuple(cfg.residual_scale), curriculum=algorithm)
        env.reset(seed=cfg.seed)
    if resuming:
        try:
            progress = json.loads((ckpt / "progress.json").read_text())
            model = algorithm_class(cfg.algo).load(ckpt / MODEL_FILE, env=env, device="cpu")
            model.load_replay_buffer(ckpt / "replay_buffer.pkl")
        except Exception as exc:  # zip, pickle, json and shape errors of many kinds
            raise ModuleError(
                f"corrupt checkpoint in {ckpt}: {type(exc).__name__}: {exc}. Nothing was changed; "
                "move the folder aside to start afresh, or restore the checkpoint") from exc
        _truncate_csv(run / "episodes.csv", progress["episodes"])
        spent = Spent.of(progress)
        evaluations = _evaluations_text(tuple(read_evaluations(run / "evaluations.csv")))
        _stderr(f"resuming {run} from its checkpoint: {spent.env_steps} env steps, {spent.episodes} episodes, "
                f"{minutes(spent.cpu_s / 60.0)} CPU-minutes; {evaluations}")
    else:
        ent_coef = cfg.ent_coef if cfg.ent_coef.startswith("auto") else float(cfg.ent_coef)
        model = algorithm_class(cfg.algo)("MlpPolicy", env, **constructor_kwargs(cfg.algo, dict(
            learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size, learning_starts=cfg.learning_starts,
            batch_size=cfg.batch_size, tau=cfg.tau, gamma=cfg.gamma, train_freq=cfg.train_freq,
            gradient_steps=cfg.gradient_steps, ent_coef=ent_coef, policy_kwargs={"net_arch": list(cfg.net_arch)},
            seed=cfg.seed, device="cpu", tensorboard_log=str(run / "tb"), verbose=0)))
        if source is not None:  # the paper's weight transfer (training.transfer)
            _stderr(f"initialised from {transfer_weights(model, source)}")
        if cfg.imitate:  # learn from a teacher first (training.imitation)
            from .imitation import imitate

            done = imitate(model, cfg.imitate, lambda: MissionEnv(cfg.aircraft, cfg.missions, reward=cfg.reward,
                                                                   gamma=cfg.gamma),
                           cfg.demo_episodes, seed=cfg.seed * 1000 + 700_000, critic_steps=cfg.critic_warmup_steps)
            (run / "imitation.json").write_text(json.dumps(done, indent=2))
            progress["wall_s"] += done["seconds"]  # the teacher's flights and the cloning count as training time
            progress["cpu_s"] += done.get("cpu_seconds", done["seconds"])
            model.learning_starts = 0  # the buffer holds the teacher's flights: learn from the first step
    return env, model, algorithm, progress


def off_policy_env(aircraft: str, missions: tuple[str, ...], reward: str, gamma: float, sensor_mix: bool,
                   residual_over: str | None, residual_scale: tuple[float, ...], index: int = 0,
                   curriculum: Algorithm2 | None = None):
    """An env of an off-policy run: the mission(s), SAC's correction to ``residual_over``'s command when
    given (companion.residual), in SB3's Monitor. Module level: picklable for --workers processes
    (``index``, env i of --envs, is the vector env's to seed)."""
    env = MissionEnv(aircraft, list(missions), reward=reward, gamma=gamma, curriculum=curriculum,
                     sensor=SensorFamily() if sensor_mix else None)
    if residual_over:
        env = ResidualEnv(env, residual_over, list(residual_scale))
    return Monitor(env)


def _set_up_ppo(cfg: TrainConfig, run: Path, ckpt: Path, resuming: bool):
    """The PPO run's envs and model: new (or from a PPO module's weights), or the checkpoint's with each
    env's flight replayed to where it was (training.ppo)."""
    from .ppo import load_model, make_envs, new_model

    envs = make_envs(cfg)
    progress = {"env_steps": 0, "episodes": 0, "wall_s": 0.0, "cpu_s": 0.0}
    try:
        if resuming:
            try:
                progress = json.loads((ckpt / "progress.json").read_text())
                model = load_model(ckpt, envs, student=cfg.fine_tunes_student)
            except Exception as exc:  # zip, pickle, json and replay errors of many kinds
                raise ModuleError(f"corrupt checkpoint in {ckpt}: {type(exc).__name__}: {exc}. Nothing was changed; "
                                  "move the folder aside to start afresh, or restore the checkpoint") from exc
            _truncate_csv(run / "episodes.csv", progress["episodes"])
            spent = Spent.of(progress)
            _stderr(f"resuming {run} from its checkpoint: {spent.env_steps} env steps, {spent.episodes} episodes, "
                    f"{minutes(spent.cpu_s / 60.0)} CPU-minutes; each env's flight replayed to where it was")
        else:
            model = new_model(cfg, envs, run)
            if cfg.fine_tunes_student:
                _stderr(f"fine-tuning the student {cfg.init_from} (its network is the actor; training.finetune)")
            elif cfg.init_from:
                model.set_parameters(str(Path(cfg.init_from).expanduser() / MODEL_FILE), exact_match=True,
                                     device="cpu")
                _stderr(f"initialised from {cfg.init_from}")
    except BaseException:
        envs.close()
        raise
    return envs, model, None, progress


def _save_progress(folder: Path, env_steps: int | None, episodes: EpisodeLog) -> None:
    """progress.json: ``env_steps`` (and the episodes) where the checkpoint is; None keeps those of the
    last checkpoint and adds the time spent since (a stop inside a rollout)."""
    from .train_callbacks import _atomic

    path = folder / "progress.json"
    if env_steps is None:
        if not path.exists():
            return
        progress = json.loads(path.read_text())
    else:
        progress = {"env_steps": env_steps, "episodes": episodes.episode}
    progress.update(wall_s=episodes.wall_s(), cpu_s=episodes.cpu_s())
    folder.mkdir(parents=True, exist_ok=True)
    _atomic(path, lambda p: Path(p).write_text(json.dumps(progress)))


def _hyperparameters(cfg: TrainConfig) -> dict:
    if cfg.fine_tunes_student:  # and the actor's widths: the student's (net_arch is the critic's)
        from .finetune import load_student

        return {**_hyperparameters_ppo(cfg), "actor_net_arch": list(load_student(cfg.init_from)["hidden"])}
    if cfg.algo == PPO:
        return _hyperparameters_ppo(cfg)
    return {k: v for k, v in asdict(cfg).items()
            if k in ("net_arch", "learning_rate", "batch_size", "train_freq", "gradient_steps", "gamma", "tau",
                     "learning_starts", "curriculum", "curriculum_counts", "ent_coef", "imitate", "demo_episodes", "critic_warmup_steps", "residual_over", "residual_scale", "sensor_mix", "eval_every",
                     "eval_episodes", "stop_at")}


def _hyperparameters_ppo(cfg: TrainConfig) -> dict:
    """The common ones and PPO's own section."""
    return {k: v for k, v in asdict(cfg).items()
            if k in ("net_arch", "learning_rate", "gamma", "envs", "ppo", "scenario", "flight_mode", "eval_every",
                     "sensor_mix", "residual_over", "residual_scale", "eval_episodes", "stop_at")}


__all__ = ["TrainConfig", "TrainOutcome", "train", "run_training", "summary", "ModuleError", "EPISODE_FIELDS"]
