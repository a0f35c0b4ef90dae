"""Deterministic evaluation during training: the measure of a learner, the best policy kept.

Training success of a stochastic policy is not the measure (SPEC section 3: 94 % training
success, 0 of 50 deterministic test starts). Every ``every_steps`` env steps,
:class:`EvalCallback` flies the current policy deterministically on ``episodes`` fixed
seeds of the run's missions and scenario (a family: the seeds draw the scenarios), with
no curriculum and no start noise beyond the scenario's own draw, and:

* logs ``eval/success``, ``eval/crash``, ... to TensorBoard and a row to
  ``RUN/evaluations.csv`` (env steps, wall, CPU minutes = wall x processes, the CPU time
  the process really used -- ``process_cpu_minutes``, user + system, the measure when other
  work shares the cores --, success, failures, median time to success);
* keeps the best evaluated policy in ``RUN/best/`` (model.zip, actor.pt, module.json with
  its evaluation), so a run that later degrades still ships its best;
* stops training once success reaches ``stop_at`` (``modpilot train --stop-at 0.95``);
* says what it does: a line through ``log`` as an evaluation starts and one with its result
  (the plain lines of a piped run), and each flight to ``display`` (a bar on a terminal);
* ends an evaluation mid-flight when ``should_stop()`` says so (Ctrl-C): the evaluation is
  dropped, nothing is written, and training stops.

The evaluation seeds (``EVAL_SEED`` + i) are disjoint from the training stream (seeded
from ``--seed``) and from ``modpilot suite``'s (50,000 + ...): the seeds that select or
stop a run never judge it.
"""
from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path
from statistics import median

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from modpilot.companion.actor import ACTOR_FILE, export_actor
from modpilot.companion.contract import MODEL_FILE, Contract, write_contract
from modpilot.companion.learned import NETWORK_FILE

from .algorithms import PLAIN_ACTOR
from .budget import minutes
from .env import MissionEnv
from .evaluate import FlightInterrupted, fly_episode

EVAL_SEED = 900_000
EVAL_FIELDS = ("evaluation", "env_steps", "wall_s", "cpu_minutes", "process_cpu_minutes", "episodes", "success", "crash", "overtake",
               "near_miss", "timeout", "time_to_success_s", "best")


class ModelPilot:
    """The SB3 model being trained, flown deterministically (the actor's mean action)."""

    def __init__(self, model):
        self.model = model
        self.name = "training"

    def reset(self, trim_throttle: float | None = None, held_throttle: float | None = None) -> None:
        pass

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.model.predict(observation, deterministic=True)[0]


class EvalCallback(BaseCallback):
    def __init__(self, run: Path, aircraft: str, missions: list[str], reward: str, *, every_steps: int,
                 episodes: int, stop_at: float | None, wall_s, cpu_s=None, processes: int = 1,
                 contract: dict | None = None,
                 scenario: str | None = None, pilot_of=None, finish_module=None, log=None, display=None,
                 should_stop=None, flight_mode: str = "manual"):
        super().__init__()
        self.log, self.display = log or (lambda _text: None), display
        self.should_stop = should_stop or (lambda: False)
        self.interrupted = False
        self.run, self.aircraft, self.missions, self.reward = run, aircraft, missions, reward
        self.every, self.episodes, self.stop_at, self.wall_s = every_steps, episodes, stop_at, wall_s
        self.cpu_s = cpu_s or (lambda: self.wall_s() * processes)
        self.processes, self.contract, self.scenario = processes, contract or {}, scenario
        self.flight_mode = flight_mode  # the mode the policy flies in (a PPO run's --flight-mode)
        self.pilot_of = pilot_of or ModelPilot  # model -> the pilot its module will be (a residual: base + it)
        self.finish_module = finish_module  # called on best/ after the actor is written
        self.path = run / "evaluations.csv"
        self.best_path = run / "best"
        self.history = read_evaluations(self.path)
        self.best = max((float(r["success"]) for r in self.history), default=-1.0)
        self.last = int(self.history[-1]["env_steps"]) if self.history else 0
        self.reached = False

    def _on_training_start(self) -> None:
        if not self.history:  # where the run starts (after imitation, the cloned actor)
            self.evaluate()

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last >= self.every:
            self.evaluate()
        return not (self.reached or self.interrupted)

    def evaluate(self) -> dict | None:
        """One evaluation: its row (also in evaluations.csv), or None when ``should_stop`` ended it."""
        self.last = self.num_timesteps
        started = time.perf_counter()
        number = len(self.history) + 1
        self.log(f"evaluation {number} at {self.num_timesteps:,} env steps: {self.episodes} flights on fixed seeds ...")
        try:
            rows = self._fly()
        except FlightInterrupted:
            self.interrupted = True
            return None
        finally:
            if self.display is not None:
                self.display.evaluated()
        row = self._row(rows, number, started)
        self.log(describe(row))
        return row

    def _fly(self) -> list[dict]:
        pilot = self.pilot_of(self.model)
        if self.display is not None:
            self.display.evaluating(self.episodes)
        rows = []
        for i in range(self.episodes):
            env = MissionEnv(self.aircraft, self.missions, reward=self.reward, scenario=self.scenario,
                             reference="flight", flight_mode=self.flight_mode)
            try:
                rows.append(fly_episode(env, [pilot] * len(self.missions), EVAL_SEED + i, stop=self.should_stop))
            finally:
                env.close()
            if self.display is not None:
                self.display.flown()
        return rows

    def _row(self, rows: list[dict], number: int, started: float) -> dict:
        success = sum(r["success"] for r in rows) / len(rows)
        times = [r["time_to_success_s"] for r in rows if r["success"]]
        wall = self.wall_s()
        row = {"evaluation": number, "env_steps": self.num_timesteps, "wall_s": round(wall, 1),
               "cpu_minutes": round(wall * self.processes / 60.0, 2),
               "process_cpu_minutes": round(self.cpu_s() / 60.0, 2), "episodes": len(rows),
               "success": round(success, 4),
               **{k: sum(r["reason"] == k for r in rows) for k in ("crash", "overtake", "near_miss", "timeout")},
               "time_to_success_s": round(median(times), 1) if times else math.nan,
               "best": success > self.best}
        for key in ("success", "crash", "overtake", "near_miss", "timeout"):
            self.logger.record(f"eval/{key}", row[key] / (1 if key == "success" else len(rows)))
        self.logger.record("eval/seconds", time.perf_counter() - started)
        if success > self.best:
            self.best = success
            self._save_best(row)
        self.history.append(row)
        _append(self.path, row)
        if self.stop_at is not None and success >= self.stop_at:
            self.reached = True
        return row

    def _save_best(self, row: dict) -> None:
        self.best_path.mkdir(parents=True, exist_ok=True)
        self.model.save(self.best_path / MODEL_FILE)
        if self.contract.get("kind") == "learned":  # a fine-tuned student (training.finetune): its network
            self.model.policy.export(self.best_path / NETWORK_FILE, self.contract["features"])
        elif PLAIN_ACTOR.get(self.contract.get("algo", "sac"), True):
            export_actor(self.model, self.best_path / ACTOR_FILE)
        write_contract(self.best_path, Contract(**{**self.contract, "env_steps": row["env_steps"],
                                                   "wall_time_s": row["wall_s"]}))
        if self.finish_module is not None:
            self.finish_module(self.best_path)
        (self.best_path / "evaluation.json").write_text(json.dumps(
            {**row, "seeds": [EVAL_SEED, EVAL_SEED + self.episodes - 1], "missions": self.missions}, indent=2))


def describe(row: dict) -> str:
    """One evaluation in a line (``training.dagger``'s words): success, failures by kind, best or not.
    ``row``: one of evaluations.csv (strings) or as just measured."""
    counts = ", ".join(f"{row.get(k, 0)} {k.replace('_', ' ')}" for k in ("crash", "overtake", "near_miss", "timeout"))
    cpu = row.get("process_cpu_minutes") or row.get("cpu_minutes")
    cpu_text = f", {minutes(float(cpu))} CPU-min" if cpu not in (None, "") else ""
    return (f"evaluation {row['evaluation']} at {int(row['env_steps']):,} env steps: {float(row['success']):.0%} "
            f"success of {row['episodes']} ({counts}){cpu_text}" + ("  -> best/" if str(row.get("best")) == "True" else ""))


def read_evaluations(path: Path) -> list[dict]:
    """The rows of a run's evaluations.csv (none when it has none)."""
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _append(path: Path, row: dict) -> None:
    new = not path.exists()
    # a run resumed from before a column existed keeps its file's header (the new column left out)
    fields = EVAL_FIELDS if new else next(csv.reader(path.open(newline="")), list(EVAL_FIELDS))
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        if new:
            writer.writeheader()
        writer.writerow(row)
