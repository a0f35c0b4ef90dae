"""The DAgger run a configuration asks for: DAgger alone (``training.dagger``) or, with ``sac_weight`` > 0,
DAgger with SAC's critics (``training.dagger_sac``). One place that knows both, so neither imports the other back."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .config import TrainConfig
from .dagger import Dagger
from .dagger_sac import DaggerSAC


def dagger_run(cfg: TrainConfig, command: str = "") -> Dagger:
    """The run ``cfg`` asks for (not started: ``.run(log)`` runs or resumes it)."""
    return DaggerSAC(cfg, command) if cfg.sac_weight > 0 else Dagger(cfg, command)


def train_dagger(cfg: TrainConfig, command: str = "", log=print) -> Path | None:
    """Run or resume a DAgger run; returns the module folder (RUN/module; None when stopped before the first
    iteration was whole). ``dagger_run(cfg).run()`` keeps the run's ``state`` (``stop_reason``, ``interrupted``)."""
    return dagger_run(cfg, command).run(log)


@dataclass(frozen=True)
class DaggerOutcome:
    """What one call of :func:`run_dagger` did (the learner interface of ``training.learners``)."""

    module: Path | None  # RUN/module (None: stopped before the first whole iteration)
    interrupted: bool  # Ctrl-C: the last whole iteration stands, its line is said
    best: Path | None = None  # RUN/best, the best evaluated student


def run_dagger(cfg: TrainConfig, command: str = "", *, log=print, display=None) -> DaggerOutcome:
    """Run or resume a DAgger run (``training.learners``' interface; DAgger says its progress in lines)."""
    run = dagger_run(cfg, command)
    module = run.run(log=log)
    best = None if module is None else module.parent / "best"
    return DaggerOutcome(module, bool(run.interrupted), best)
