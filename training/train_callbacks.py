"""The SB3 callbacks of a training run (``training.train``): the episode log and the budgets it
stops at, the checkpoint, the stop on SIGINT / SIGTERM, the progress towards the budget."""
from __future__ import annotations

import csv
import json
import signal
import time
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback

from .budget import Spent, count, leading, minutes
from .config import TrainConfig
from .curriculum import Algorithm2
from .modules import MODEL_FILE

EPISODE_FIELDS = ("episode", "env_steps", "steps", "score", "reason", "success", "score_success",
                  "zone_km", "noise_scale", "D_km", "AA_deg", "HCA_deg", "wall_s")


class EpisodeLog(BaseCallback):
    """Appends one CSV row per finished episode; stops at an episode budget."""

    def __init__(self, path: Path, start_episode: int, algorithm: Algorithm2 | None,
                 max_episodes: int | None, wall_offset_s: float, max_wall_s: float | None = None,
                 cpu_offset_s: float = 0.0, max_cpu_s: float | None = None, extra_cpu_s=None):
        super().__init__()
        self.extra_cpu_s = extra_cpu_s or (lambda: 0.0)  # CPU seconds of this session's worker processes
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
        return self.cpu_offset_s + time.process_time() - self.started_cpu + self.extra_cpu_s()

    def _on_training_end(self) -> None:
        self.file.close()


class SignalStop:
    """SIGINT / SIGTERM while a run trains: noted (``received``), and training stops at its next env
    step. The handlers stay until the checkpoint and the module are written, so that a second
    Ctrl-C cannot cut those short."""

    def __init__(self):
        self.received: str | None = None  # "SIGINT" or "SIGTERM"

    @property
    def requested(self) -> bool:
        return self.received is not None

    def _note(self, signum: int, _frame) -> None:
        self.received = self.received or signal.Signals(signum).name

    def __enter__(self) -> "SignalStop":
        self._previous = {sig: signal.signal(sig, self._note) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *_exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


class StopOnSignal(BaseCallback):
    """Ends training at the first env step after a signal (``SignalStop``)."""

    def __init__(self, stop: SignalStop):
        super().__init__()
        self.stop = stop

    def _on_step(self) -> bool:
        return not self.stop.requested


class BudgetProgress(BaseCallback):
    """The run's share of the limit that will stop it (``training.budget.leading``) to ``display``,
    at most every ``period_s`` seconds."""

    def __init__(self, cfg: TrainConfig, log: "EpisodeLog", display, period_s: float = 0.5):
        super().__init__()
        self.cfg, self.log, self.display, self.period_s = cfg, log, display, period_s
        self.last = -float("inf")

    def _on_training_start(self) -> None:
        self.report()

    def _on_step(self) -> bool:
        if time.monotonic() - self.last >= self.period_s:
            self.report()
        return True

    def _on_training_end(self) -> None:
        self.report()

    def report(self) -> None:
        self.last = time.monotonic()
        spent = Spent(self.model.num_timesteps, self.log.episode, self.log.wall_s(), self.log.cpu_s())
        limit = leading(self.cfg, spent)
        figures = [limit.text()]
        if limit.unit != "env steps":
            figures.append(count(spent.env_steps, "env step"))
        if limit.unit != "episodes":
            figures.append(count(spent.episodes, "episode"))
        if limit.unit != "CPU-minutes":
            figures.append(f"{minutes(spent.cpu_s / 60.0)} CPU-min")
        self.display.budget(min(1.0, limit.share), " · ".join(figures))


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


__all__ = ["EPISODE_FIELDS", "EpisodeLog", "SignalStop", "StopOnSignal", "BudgetProgress", "Checkpoint"]
