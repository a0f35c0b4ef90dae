"""The budget of a training run: how much of it is spent, which limit stops the run, how to give more.

A run's limits (``--env-steps`` or ``--episodes``, ``--wall-minutes``, ``--cpu-minutes``) count the
whole run, every session of it together -- as ``training.dagger``'s do: ``--cpu-minutes 30`` on a
resumed run that has used 20 CPU-minutes trains 10 more, on one that has used 30 none (and says
so: :func:`nothing_left`). The run stops at the first limit it reaches; the progress bar follows
the limit nearest to its end (:func:`leading`), which at the rates so far is the one that stops it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .config import TrainConfig


def minutes(value_min: float) -> str:
    """Minutes for people: one decimal, two below a tenth (a tiny run is not "0.0")."""
    return f"{value_min:.2f}" if abs(value_min) < 0.1 else f"{value_min:.1f}"


def count(n: int, word: str) -> str:
    """``1 episode``, ``2 episodes``, ``1,200 env steps``."""
    return f"{n:,} {word if n == 1 else word + 's'}"


@dataclass(frozen=True)
class Spent:
    """What a run has used so far, every session together (``checkpoint/progress.json``)."""

    env_steps: int
    episodes: int
    wall_s: float
    cpu_s: float

    @classmethod
    def of(cls, progress: dict) -> "Spent":
        # runs saved before CPU time was kept: their wall time stands for it
        return cls(int(progress["env_steps"]), int(progress["episodes"]), float(progress["wall_s"]),
                   float(progress.get("cpu_s", progress["wall_s"])))


@dataclass(frozen=True)
class Limit:
    """One limit of the budget, in its own unit."""

    option: str  # the command-line option that set it, e.g. "--cpu-minutes"
    given: float  # the limit, e.g. 30.0
    used: float  # how much of it the run has used, in the same unit
    unit: str  # e.g. "CPU-minutes"

    @property
    def share(self) -> float:
        return self.used / self.given if self.given > 0 else 1.0

    @property
    def spent(self) -> bool:
        return self.used >= self.given

    def text(self) -> str:
        """``--cpu-minutes 30: 12.5 of 30 CPU-minutes``."""
        used = f"{self.used:,.0f}" if self.unit in ("env steps", "episodes") else minutes(self.used)
        return f"{self.option} {self.given:g}: {used} of {self.given:,g} {self.unit}"

    def reason(self) -> str:
        """Why it stopped the run, in ``training.dagger``'s words."""
        if self.unit == "CPU-minutes":
            return f"{self.option} {self.given:g} spent ({minutes(self.used)} CPU-minutes over the run)"
        if self.unit == "minutes":
            return f"{self.option} {self.given:g} spent ({minutes(self.used)} minutes over the run)"
        return f"{self.option} {self.given:g} flown"

    def more(self) -> str:
        """A larger limit that continues the run: twice the steps or episodes, 30 minutes more."""
        if self.unit in ("env steps", "episodes"):
            return f"{self.option} {2 * int(self.given)}"
        return f"{self.option} {math.ceil(self.used) + 30}"


def limits(cfg: TrainConfig, spent: Spent) -> list[Limit]:
    """The run's limits (episodes replace env steps when given, as in ``training.train``)."""
    found = []
    if cfg.episodes is not None:
        found.append(Limit("--episodes", cfg.episodes, spent.episodes, "episodes"))
    elif cfg.env_steps:
        found.append(Limit("--env-steps", cfg.env_steps, spent.env_steps, "env steps"))
    if cfg.wall_minutes is not None:
        found.append(Limit("--wall-minutes", cfg.wall_minutes, spent.wall_s / 60.0, "minutes"))
    if cfg.cpu_minutes is not None:
        found.append(Limit("--cpu-minutes", cfg.cpu_minutes, spent.cpu_s / 60.0, "CPU-minutes"))
    return found


def leading(cfg: TrainConfig, spent: Spent) -> Limit:
    """The limit nearest to its end: the one that stops the run if the rates so far hold."""
    return max(limits(cfg, spent), key=lambda limit: limit.share)


_ORDER = ("--cpu-minutes", "--wall-minutes", "--episodes", "--env-steps")  # training.dagger's order


def spent_limits(cfg: TrainConfig, spent: Spent) -> list[Limit]:
    return sorted((limit for limit in limits(cfg, spent) if limit.spent), key=lambda limit: _ORDER.index(limit.option))


def stop_reason(cfg: TrainConfig, spent: Spent, best_success: float | None = None) -> str | None:
    """Why the run stops now (a limit spent, ``--stop-at`` reached), or None."""
    spent_now = spent_limits(cfg, spent)
    if spent_now:
        return spent_now[0].reason()
    if cfg.stop_at is not None and best_success is not None and best_success >= cfg.stop_at:
        return f"--stop-at {cfg.stop_at:g} reached ({best_success:.0%})"
    return None


def nothing_left(cfg: TrainConfig, spent: Spent, best_success: float | None = None) -> str | None:
    """A resumed run whose budget was spent before this session: one line saying so and how to go on
    (``training.dagger``'s words); None when there is budget left."""
    reason = stop_reason(cfg, spent, best_success)
    if reason is None:
        return None
    more = " ".join(limit.more() for limit in spent_limits(cfg, spent)) or "a higher --stop-at"
    return (f"{reason} before this session: nothing to do. The budget counts the whole run -- give a larger one "
            f"to continue (e.g. {more}), or another --run-dir for a new run")


class PlainProgress:
    """A training run's progress as plain lines through ``log``: one each time the leading limit
    passes another ``every`` of its share (for logs and pipes; ``modpilot.progress`` draws bars)."""

    def __init__(self, log, every: float = 0.05):
        self.log, self.every = log, every
        self.next_share: float | None = None

    def __enter__(self) -> "PlainProgress":
        return self

    def __exit__(self, *_exc) -> None:
        return None

    def budget(self, share: float, text: str) -> None:
        if self.next_share is None:  # the first report: a resumed run starts part of the way in
            self.next_share = (math.floor(share / self.every) + 1) * self.every
        if share >= self.next_share:
            self.log(f"training: {min(share, 1.0):.0%} of the budget ({text})")
            self.next_share = (math.floor(share / self.every) + 1) * self.every

    def evaluating(self, flights: int) -> None:
        return None

    def flown(self) -> None:
        return None

    def evaluated(self) -> None:
        return None


__all__ = ["minutes", "count", "Spent", "Limit", "limits", "leading", "spent_limits", "stop_reason", "nothing_left",
           "PlainProgress"]
