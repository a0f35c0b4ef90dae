"""``--algo ppo``: SB3's PPO over N envs stepped together, resumable exactly.

What differs from the off-policy learners of ``training.train`` (which runs all of them):

* **the envs** -- ``cfg.envs`` copies of the mission's env (``training.registration.mission_env``:
  the scenario family and flight mode asked for), in ``cfg.workers`` processes (``training.vector``)
  or Ray actors (``cfg.worker_backend = "ray"``, on the cluster at ``cfg.ray_address``),
  each wrapped in :class:`~training.resumable.Resumable` and SB3's ``Monitor``; env i's first
  flight is seeded ``cfg.seed + i``;
* **the model** -- ``PPO("MlpPolicy")`` with the ``ppo`` section of the config (``PpoSettings``), the
  common ``learning_rate``, ``gamma`` and ``net_arch`` (actor and critic each), one torch thread;
* **the checkpoint** -- at every rollout boundary (after an update, before the next rollout: the
  only point where PPO holds no data in flight): model.zip (with the optimiser), the random
  generators (torch, numpy, Python), each env's flight in progress (how it began and its actions:
  ``Resumable.snapshot``) and the counters. A resume replays each env's flight to where it was and
  restores the generators, so it continues as if never stopped: the same updates and the same
  weights (tests/training/test_ppo.py). A stop between boundaries (Ctrl-C, a budget, a dead
  worker) keeps the last boundary: at most one rollout of experience is flown again.
"""
from __future__ import annotations

import functools
import os
import pickle
import random
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor

from modpilot.companion.contract import MODEL_FILE

from .config import TrainConfig
from .registration import mission_env
from .resumable import Resumable
from .vector import make_vec_env

STATE_FILE = "ppo_state.pkl"  # generators, envs' flights in progress, SB3's episode-start flags


def _env(cfg_missions: tuple[str, ...], aircraft: str, scenario: str | None, flight_mode: str, reward: str,
         gamma: float, index: int, features: str | None = None, sensor_mix: bool = False,
         residual: tuple[str, list[float]] | None = None):
    """Env ``index`` of a PPO run (module level: picklable for worker processes). ``features``: seen
    through a learned module's feature set (a student being fine-tuned); ``sensor_mix``: telemetry
    drawn per flight (training.sensing.SensorFamily); ``residual``: (base module, scale), the action a
    correction to the base's command (training.residual_env)."""
    from .sensing import SensorFamily

    env = mission_env(cfg_missions[0], aircraft, scenario=scenario, flight_mode=flight_mode, reward=reward,
                      gamma=gamma, sensor=SensorFamily() if sensor_mix else None)
    if residual is not None:
        from .residual_env import ResidualEnv

        env = ResidualEnv(env, *residual)
    if features is not None:
        from .finetune import FeatureObservation

        env = FeatureObservation(env, features)
    return Resumable(Monitor(env))


def make_envs(cfg: TrainConfig):
    """The run's VecEnv: ``cfg.envs`` envs in ``cfg.workers`` processes, seeded ``cfg.seed + i``."""
    factory = functools.partial(_env, tuple(cfg.missions), cfg.aircraft, cfg.scenario, cfg.flight_mode, cfg.reward,
                                cfg.gamma, features=cfg.features if cfg.fine_tunes_student else None,
                                sensor_mix=cfg.sensor_mix,
                                residual=(cfg.residual_over, list(cfg.residual_scale)) if cfg.residual_over else None)
    if cfg.worker_backend == "ray":
        from .ray_workers import connect, ray_vec_env

        connect(cfg.ray_address, cpus=cfg.workers)
        envs = ray_vec_env(factory, cfg.envs, cfg.workers)
    else:
        envs = make_vec_env(factory, cfg.envs, cfg.workers)
    envs.seed(cfg.seed)
    return envs


def new_model(cfg: TrainConfig, envs, run: Path) -> PPO:
    p = cfg.ppo
    arch = list(cfg.net_arch)
    if cfg.fine_tunes_student:  # the student's network as the actor (training.finetune)
        from .finetune import AnchoredPPO, StudentPolicy, load_student

        return AnchoredPPO(StudentPolicy, envs, learning_rate=cfg.learning_rate, n_steps=p.n_steps,
                           batch_size=p.batch_size, n_epochs=p.n_epochs, gamma=cfg.gamma, gae_lambda=p.gae_lambda,
                           clip_range=p.clip_range, ent_coef=p.ent_coef, vf_coef=p.vf_coef,
                           max_grad_norm=p.max_grad_norm, critic_warmup_steps=p.critic_warmup_steps,
                           anchor_weight=p.anchor_weight, anchor_half_life_steps=p.anchor_half_life_steps,
                           critic_learning_rate=p.critic_learning_rate,
                           policy_kwargs={"student": load_student(cfg.init_from), "vf_arch": arch,
                                          "log_std_init": p.log_std_init},
                           seed=cfg.seed, device="cpu", tensorboard_log=str(run / "tb"), verbose=0)
    model = PPO("MlpPolicy", envs, learning_rate=cfg.learning_rate, n_steps=p.n_steps, batch_size=p.batch_size,
                n_epochs=p.n_epochs, gamma=cfg.gamma, gae_lambda=p.gae_lambda, clip_range=p.clip_range,
                ent_coef=p.ent_coef, vf_coef=p.vf_coef, max_grad_norm=p.max_grad_norm,
                policy_kwargs={"net_arch": {"pi": arch, "vf": arch}, "log_std_init": p.log_std_init},
                seed=cfg.seed, device="cpu", tensorboard_log=str(run / "tb"), verbose=0)
    if cfg.residual_over:  # a zero correction: the run starts flying exactly its base (ResiP, Ankile et al. 2024)
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
    return model


def load_model(ckpt: Path, envs, student: bool = False) -> PPO:
    """The model at the checkpoint, its envs' flights replayed and its generators restored. ``student``:
    a fine-tuned student's (training.finetune.AnchoredPPO)."""
    if student:
        from .finetune import AnchoredPPO as cls
    else:
        cls = PPO
    model = cls.load(ckpt / MODEL_FILE, env=envs, device="cpu")  # re-seeds torch and numpy: restored below
    with (ckpt / STATE_FILE).open("rb") as f:
        state = pickle.load(f)
    observations = [envs.env_method("restore", flight, indices=[i])[0] for i, flight in enumerate(state["flights"])]
    model._last_obs = np.stack(observations)
    model._last_episode_starts = np.asarray(state["episode_starts"], dtype=bool)
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    return model


def worker_cpu_s(envs) -> float:
    """CPU seconds (user + system) the envs' workers have used (0 for envs in this process): read from
    /proc for processes here, asked of Ray actors."""
    from .vector import ShardedVecEnv

    processes = getattr(envs, "processes", None)
    if not processes:
        return envs.worker_cpu_s() if isinstance(envs, ShardedVecEnv) else 0.0
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for process in processes:
        if process is None:  # the share stepped in this process: its CPU is this process's
            continue
        try:
            fields = Path(f"/proc/{process.pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / tick  # utime, stime (proc(5), fields 14 and 15)
        except (OSError, IndexError, ValueError):
            pass
    return total


class WorkerCpu:
    """The workers' CPU seconds, read at most every ``period_s`` (a /proc read per local worker, a request per Ray
    actor)."""

    def __init__(self, envs, period_s: float = 1.0):
        self.envs, self.period_s = envs, period_s
        self._value, self._at = 0.0, -float("inf")

    def __call__(self) -> float:
        if time.monotonic() - self._at >= self.period_s:
            self._value, self._at = worker_cpu_s(self.envs), time.monotonic()
        return self._value


class RolloutCheckpoint(BaseCallback):
    """The checkpoint of an on-policy run, at rollout boundaries (see the module's docstring)."""

    def __init__(self, folder: Path, save_progress):
        super().__init__()
        self.folder, self.save_progress = folder, save_progress
        self.last = None  # env steps of the last checkpoint
        self.at_boundary = False  # a rollout was collected and the update after it ran

    def _on_training_start(self) -> None:
        self.last = self.model.num_timesteps  # a new run at 0, a resumed one at its checkpoint

    def _on_rollout_start(self) -> None:
        self.at_boundary = False
        if self.model.num_timesteps != self.last:
            self.save()

    def _on_rollout_end(self) -> None:
        self.at_boundary = True  # the update follows (learn() calls train() after every full rollout)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self.at_boundary and self.model.num_timesteps != self.last:
            self.save()
        else:  # stopped inside a rollout: the last boundary stands, the time spent is added to it
            self.save_progress(self.folder, None)

    def save(self) -> None:
        from .train_callbacks import _atomic

        self.last = self.model.num_timesteps
        self.folder.mkdir(parents=True, exist_ok=True)
        state = {"flights": self.training_env.env_method("snapshot"),
                 "episode_starts": [bool(x) for x in self.model._last_episode_starts],
                 "torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}
        _atomic(self.folder / MODEL_FILE, lambda p: self.model.save(p))
        _atomic(self.folder / STATE_FILE, lambda p: Path(p).write_bytes(pickle.dumps(state)))
        self.save_progress(self.folder, self.model.num_timesteps)


__all__ = ["RolloutCheckpoint", "STATE_FILE", "WorkerCpu", "load_model", "make_envs", "new_model", "worker_cpu_s"]
