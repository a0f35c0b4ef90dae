"""Train one module (aircraft x mission) with SB3 SAC: resumable, logged, budgeted.

A run folder holds::

    config.json          the TrainConfig of the run
    episodes.csv         one row per finished training episode
    tb/                  TensorBoard logs (SB3 logger: rollout/, train/, curriculum/)
    checkpoint/          model.zip, replay_buffer.pkl, curriculum.json, progress.json
    evaluations.csv      deterministic evaluations on fixed seeds (--eval-every; training.eval_callback)
    best/                the best evaluated policy: model.zip + actor.pt + module.json + evaluation.json
    module/              the trained module at the end: model.zip + module.json (contract)

Ctrl-C (SIGINT) or SIGTERM stops a run cleanly: a last checkpoint and the module are
written. Starting the same command again resumes from ``checkpoint/`` (model, replay
buffer, curriculum state, episode count; the CSV is cut back to the checkpoint), also
after a hard kill, which loses at most ``checkpoint_every`` env steps.
Checkpoint files are written to a temporary name and renamed, so a kill mid-write never
leaves a broken checkpoint behind. A run that fails before its first step (a bad option, a
source module that cannot be transferred: ``training.transfer``) leaves no folder behind.
"""
from __future__ import annotations

import csv
import hashlib
import json
import shlex
import shutil
import signal
import sys
import time
from dataclasses import asdict
from pathlib import Path

import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.monitor import Monitor

from modpilot.companion.actor import ACTOR_FILE, export_actor
from modpilot.companion.missions import load_mission

from .curriculum import Algorithm2, CurriculumCallback
from .env import MissionEnv
from .config import TrainConfig
from .algorithms import PLAIN_ACTOR, algorithm_class, constructor_kwargs
from .eval_callback import EvalCallback
from .residual_env import ResidualEnv, finish_residual_module, residual_pilot
from .sensing import SensorFamily
from .modules import MODEL_FILE, Contract, ModuleError, write_contract
from .transfer import check_source, transfer_weights

EPISODE_FIELDS = ("episode", "env_steps", "steps", "score", "reason", "success", "score_success",
                  "zone_km", "noise_scale", "D_km", "AA_deg", "HCA_deg", "wall_s")


class EpisodeLog(BaseCallback):
    """Appends one CSV row per finished episode; stops at an episode budget."""

    def __init__(self, path: Path, start_episode: int, algorithm: Algorithm2 | None,
                 max_episodes: int | None, wall_offset_s: float, max_wall_s: float | None = None,
                 cpu_offset_s: float = 0.0, max_cpu_s: float | None = None):
        super().__init__()
        self.path, self.episode = path, start_episode
        self.algorithm, self.max_episodes, self.max_wall_s = algorithm, max_episodes, max_wall_s
        self.wall_offset_s, self.cpu_offset_s, self.max_cpu_s = wall_offset_s, cpu_offset_s, max_cpu_s
        self.started, self.started_cpu = time.perf_counter(), time.process_time()

    def _on_training_start(self) -> None:
        new = not self.path.exists()
        self.file = self.path.open("a", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=EPISODE_FIELDS)
        if new:
            self.writer.writeheader()

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if not done or "reason" not in info:
                continue
            self.episode += 1
            row = {k: info.get(k) for k in EPISODE_FIELDS}
            row.update(episode=self.episode, env_steps=self.num_timesteps,
                       wall_s=round(self.wall_s(), 1))
            self.writer.writerow({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()})
            self.file.flush()
            self.logger.record("episode/score", info["score"])
            self.logger.record("episode/success", float(info["success"]))
        if self.max_episodes is not None and self.episode >= self.max_episodes:
            return False
        if self.max_cpu_s is not None and self.cpu_s() >= self.max_cpu_s:
            return False
        return self.max_wall_s is None or self.wall_s() < self.max_wall_s

    def wall_s(self) -> float:
        return self.wall_offset_s + time.perf_counter() - self.started

    def cpu_s(self) -> float:
        """CPU seconds (user + system, all threads) this run has used: unlike wall x processes, not
        inflated when other work shares the cores."""
        return self.cpu_offset_s + time.process_time() - self.started_cpu

    def _on_training_end(self) -> None:
        self.file.close()


class StopOnSignal(BaseCallback):
    """SIGINT / SIGTERM end training cleanly: the checkpoint and the module are written."""

    def __init__(self):
        super().__init__()
        self.requested = False

    def _on_training_start(self) -> None:
        self._previous = {sig: signal.signal(sig, self._request) for sig in (signal.SIGINT, signal.SIGTERM)}

    def _request(self, *_args) -> None:
        self.requested = True

    def _on_step(self) -> bool:
        return not self.requested

    def _on_training_end(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


class Checkpoint(BaseCallback):
    """Every ``every`` env steps (and at the end): model, replay buffer, curriculum, progress."""

    def __init__(self, folder: Path, every: int, log: EpisodeLog, algorithm: Algorithm2 | None):
        super().__init__()
        self.folder, self.every, self.log, self.algorithm = folder, every, log, algorithm
        self.last = 0

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last >= self.every:
            self.save()
        return True

    def _on_training_end(self) -> None:
        self.save()

    def save(self) -> None:
        self.last = self.num_timesteps
        self.folder.mkdir(parents=True, exist_ok=True)
        _atomic(self.folder / MODEL_FILE, lambda p: self.model.save(p))
        _atomic(self.folder / "replay_buffer.pkl", lambda p: self.model.save_replay_buffer(p))
        if self.algorithm is not None:
            self.algorithm.save(self.folder / "curriculum.json")
        progress = {"env_steps": self.num_timesteps, "episodes": self.log.episode,
                    "wall_s": self.log.wall_s(), "cpu_s": self.log.cpu_s()}
        _atomic(self.folder / "progress.json", lambda p: Path(p).write_text(json.dumps(progress)))


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    write(tmp)
    if not tmp.exists() and tmp.with_suffix(tmp.suffix + ".zip").exists():  # SB3 appends .zip
        tmp = tmp.with_suffix(tmp.suffix + ".zip")
    tmp.replace(path)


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


def train(cfg: TrainConfig, command: str = "", progress_bar: bool = True) -> Path:
    """Run (or resume) training; returns the module folder."""
    cfg.validate()
    torch.set_num_threads(cfg.torch_threads)
    run = Path(cfg.run_dir).expanduser()
    ckpt = run / "checkpoint"
    resuming = (ckpt / "progress.json").exists()
    if resuming:
        try:
            saved = json.loads((run / "config.json").read_text())
        except (OSError, ValueError) as exc:
            raise ModuleError(f"corrupt run config {run / 'config.json'}: {exc}") from exc
        # a run saved before a field existed ran with that field's default
        saved = {**{k: v for k, v in asdict(TrainConfig()).items() if k not in saved}, **saved}
        ignored = ("env_steps", "episodes", "wall_minutes", "cpu_minutes", "missions_sha256")
        if {k: v for k, v in saved.items() if k not in ignored} != \
                {k: v for k, v in asdict(cfg).items() if k not in ignored}:
            raise ValueError(f"{run} holds a run with another config ({run / 'config.json'}); "
                             "resume with the same options, or choose another --run-dir")
    source = check_source(cfg) if cfg.init_from and not resuming else None  # before anything is written
    created = not run.exists()
    run.mkdir(parents=True, exist_ok=True)
    try:
        env, model, algorithm, progress = _set_up(cfg, run, ckpt, resuming, source, saved if resuming else None)
    except BaseException:
        if created:  # a run that never started leaves no folder behind (a bare config.json misleads)
            shutil.rmtree(run, ignore_errors=True)
        raise
    log = EpisodeLog(run / "episodes.csv", progress["episodes"], algorithm, cfg.episodes, progress["wall_s"],
                     None if cfg.wall_minutes is None else cfg.wall_minutes * 60.0,
                     cpu_offset_s=progress.get("cpu_s", progress["wall_s"]),  # older runs: wall as CPU
                     max_cpu_s=None if cfg.cpu_minutes is None else cfg.cpu_minutes * 60.0)
    contract = dict(kind="residual" if cfg.residual_over else "sac", algo=cfg.algo, aircraft=cfg.aircraft, missions=list(cfg.missions), reward=cfg.reward,
                    command=command or shlex.join(sys.argv), seed=cfg.seed, init_from=cfg.init_from or cfg.imitate,
                    hyperparameters=_hyperparameters(cfg))
    residual_hooks = {}
    if cfg.residual_over:
        residual_hooks = dict(pilot_of=lambda model: residual_pilot(model, cfg.residual_over, cfg.residual_scale),
                              finish_module=lambda folder: finish_residual_module(folder, cfg.residual_over,
                                                                                  cfg.residual_scale))
    evaluator = None
    if cfg.eval_every:
        evaluator = EvalCallback(run, cfg.aircraft, list(cfg.missions), cfg.reward, every_steps=cfg.eval_every,
                                 episodes=cfg.eval_episodes, stop_at=cfg.stop_at, wall_s=log.wall_s, cpu_s=log.cpu_s,
                                 contract=contract, **residual_hooks)
    callbacks = CallbackList([StopOnSignal(), log, Checkpoint(ckpt, cfg.checkpoint_every, log, algorithm)]
                             + ([CurriculumCallback(algorithm)] if algorithm else [])
                             + ([evaluator] if evaluator else []))
    budget = cfg.env_steps if cfg.episodes is None else 10**12  # episodes: the log stops it
    remaining = max(0, budget - progress["env_steps"]) if cfg.episodes is None else budget
    if remaining and (cfg.episodes is None or progress["episodes"] < cfg.episodes):
        model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=progress_bar,
                    reset_num_timesteps=not resuming, tb_log_name=cfg.algo)
    final = json.loads((ckpt / "progress.json").read_text()) if (ckpt / "progress.json").exists() else progress
    module = run / "module"
    module.mkdir(exist_ok=True)
    model.save(module / MODEL_FILE)
    if PLAIN_ACTOR[cfg.algo]:
        export_actor(model, module / ACTOR_FILE)
    write_contract(module, Contract(**contract, env_steps=final["env_steps"], episodes=final["episodes"],
                                    wall_time_s=round(final["wall_s"], 1)))
    if cfg.residual_over:
        finish_residual_module(module, cfg.residual_over, cfg.residual_scale)
    env.close()
    return module


def _set_up(cfg: TrainConfig, run: Path, ckpt: Path, resuming: bool, source, saved: dict | None):
    """config.json, the env and the model (new, transferred, imitated or resumed from the checkpoint)."""
    missions_sha = _missions_digest(cfg.missions)
    if resuming and saved.get("missions_sha256", missions_sha) != missions_sha:
        raise ValueError(f"the mission file(s) {cfg.missions} changed since {run} started (their rewards "
                         "or conditions differ): resume with the files the run began with, or start a new run")
    (run / "config.json").write_text(json.dumps({**asdict(cfg), "missions_sha256": missions_sha}, indent=2))

    mission_last = load_mission(cfg.missions[-1])
    algorithm = None
    progress = {"env_steps": 0, "episodes": 0, "wall_s": 0.0, "cpu_s": 0.0}
    if cfg.curriculum:
        state = Algorithm2.load_state(ckpt / "curriculum.json") if resuming else None
        algorithm = Algorithm2(mission_last.curriculum, state, counts=cfg.curriculum_counts)
    env = MissionEnv(cfg.aircraft, cfg.missions, reward=cfg.reward, gamma=cfg.gamma, curriculum=algorithm,
                     sensor=SensorFamily() if cfg.sensor_mix else None)
    if cfg.residual_over:  # SAC chooses a correction to the base module's command (companion.residual)
        env = ResidualEnv(env, cfg.residual_over, cfg.residual_scale)
    env = Monitor(env)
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
        print(f"resuming {run} from its checkpoint: {progress['env_steps']} env steps, "
              f"{progress['episodes']} episodes", file=sys.stderr, flush=True)
    else:
        ent_coef = cfg.ent_coef if cfg.ent_coef.startswith("auto") else float(cfg.ent_coef)
        model = algorithm_class(cfg.algo)("MlpPolicy", env, **constructor_kwargs(cfg.algo, dict(
            learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size, learning_starts=cfg.learning_starts,
            batch_size=cfg.batch_size, tau=cfg.tau, gamma=cfg.gamma, train_freq=cfg.train_freq,
            gradient_steps=cfg.gradient_steps, ent_coef=ent_coef, policy_kwargs={"net_arch": list(cfg.net_arch)},
            seed=cfg.seed, device="cpu", tensorboard_log=str(run / "tb"), verbose=0)))
        if source is not None:  # the paper's weight transfer (training.transfer)
            print(f"initialised from {transfer_weights(model, source)}", file=sys.stderr, flush=True)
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


def _hyperparameters(cfg: TrainConfig) -> dict:
    return {k: v for k, v in asdict(cfg).items()
            if k in ("net_arch", "learning_rate", "batch_size", "train_freq", "gradient_steps", "gamma", "tau",
                     "learning_starts", "curriculum", "curriculum_counts", "ent_coef", "imitate", "demo_episodes", "critic_warmup_steps", "residual_over", "residual_scale", "sensor_mix", "eval_every",
                     "eval_episodes", "stop_at")}


__all__ = ["TrainConfig", "train", "ModuleError", "EPISODE_FIELDS"]
