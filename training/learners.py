"""The learners of ``modpilot train --algo``: one table, learner -> how it trains, what it writes.

Every learner has the same interface, its runner's: ``run(cfg, command, log=..., display=...)`` runs or
resumes a run within its budget (``--env-steps`` / ``--episodes``, ``--wall-minutes``,
``--cpu-minutes``: the run's totals over every session), checkpoints it, says its progress through
``display`` and its end (why it stopped, its figures, the next command) through ``log``, writes the
module to ``RUN/module`` (and the best evaluated one to ``RUN/best``), and returns an outcome with
``module`` (the folder, or None) and ``interrupted`` (Ctrl-C: its one line is said).

Adding a learner: a row here, its runner, its hyperparameters as a section of ``TrainConfig`` (as
``ppo`` is: ``training.config.PpoSettings``, ``--ppo-*`` options) and, when it writes a new kind of
module, a row of ``companion.kinds`` (its loader and shipper).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LearnerEntry:
    name: str  # --algo
    summary: str  # what it is, in words (modpilot train --help)
    runner: str  # entry point "module:function" of its run (the interface above)
    section: str | None  # TrainConfig's section of its own hyperparameters (None: flat fields of its group)
    kind: str  # the module kind it writes (companion.kinds)
    help_group: str  # the title of its options' group in `modpilot train --help`


SB3_OFF_POLICY = "--algo sac, tqc, crossq, sbx-sac, sbx-crossq (SB3's off-policy learners, one env: training.train)"
PPO_GROUP = "--algo ppo (SB3's PPO over N envs at once: training.ppo)"
DAGGER_GROUP = "--algo dagger (a learned module taught by a teacher: training.dagger)"
_SB3 = "modpilot.training.train:run_training"

LEARNER_TABLE: dict[str, LearnerEntry] = {entry.name: entry for entry in (
    LearnerEntry("sac", "SB3's Soft Actor-Critic (the paper's learner)", _SB3, None, "sac", SB3_OFF_POLICY),
    LearnerEntry("tqc", "sb3-contrib's Truncated Quantile Critics", _SB3, None, "sac", SB3_OFF_POLICY),
    LearnerEntry("crossq", "sb3-contrib's CrossQ", _SB3, None, "sac", SB3_OFF_POLICY),
    LearnerEntry("ppo", "SB3's PPO over --envs envs, resumed exactly", _SB3, "ppo", "sac", PPO_GROUP),
    LearnerEntry("sbx-sac", "SBX's SAC (JAX)", _SB3, None, "sac", SB3_OFF_POLICY),
    LearnerEntry("sbx-crossq", "SBX's CrossQ (JAX)", _SB3, None, "sac", SB3_OFF_POLICY),
    LearnerEntry("dagger", "DAgger: a network over estimated features imitating a teacher on its own states",
                 "modpilot.training.dagger_runs:run_dagger", None, "learned", DAGGER_GROUP),
)}
LEARNER_NAMES = tuple(LEARNER_TABLE)


def learner_entry(name: str) -> LearnerEntry:
    if name not in LEARNER_TABLE:
        raise ValueError(f"algo={name!r}: expected one of {list(LEARNER_TABLE)}")
    return LEARNER_TABLE[name]


def runner(name: str):
    """The run function of learner ``name`` (imported now)."""
    from modpilot.companion.kinds import entry_point

    return entry_point(learner_entry(name).runner)


__all__ = ["DAGGER_GROUP", "LEARNER_NAMES", "LEARNER_TABLE", "LearnerEntry", "PPO_GROUP", "SB3_OFF_POLICY",
           "learner_entry", "runner"]
