"""The learners ``modpilot train --algo`` can use: SB3's SAC and its maintained siblings.

All are off-policy actor-critics with SAC's squashed-Gaussian actor and SB3's API, so the
env, callbacks, checkpoints and transfer work alike:

* ``sac``: Stable-Baselines3 SAC (the paper's learner, the default);
* ``tqc``: sb3-contrib's Truncated Quantile Critics (SAC with distributional critics, the
  top quantiles dropped against over-estimation);
* ``crossq``: sb3-contrib's CrossQ (no target networks, batch-renormalised critics and
  actor, learning rate 1e-3 in its paper): its actor has batch renormalisation, which
  ``actor.pt`` does not hold, so a CrossQ module flies from ``model.zip`` (sb3-contrib on
  board);
* ``sbx-sac``, ``sbx-crossq``: SBX, the JAX implementations of SAC and CrossQ by SB3's
  maintainers (same API: callbacks, checkpoints and replay buffers work alike). JAX is a
  large dependency (about 800 MB with flax, optax and a tensorflow-probability nightly): the
  ``sbx`` extra (``pip install -e '.[sbx]'``), installed by neither the main nor the test set-up.
  Their actors are flax networks: modules fly from ``model.zip`` with SBX on board.

Which is fastest per CPU-minute on the tracking family is what ``bench/learning_speed.py``
measures (docs/training.md).
"""
from __future__ import annotations

from modpilot.companion.policy import LEARNERS, learner, learner_class

ALGOS = tuple(LEARNERS)
PLAIN_ACTOR = {name: row.plain_actor for name, row in LEARNERS.items()}  # actor.pt can hold the actor


def algorithm_class(name: str):
    """The SB3-style class of learner ``name`` (``companion.policy.LEARNERS``: the one table)."""
    return learner_class(name)


def constructor_kwargs(name: str, kwargs: dict) -> dict:
    """SAC's keyword arguments adapted to learner ``name`` (CrossQ has no target networks: no tau)."""
    if not learner(name).target_networks:
        return {k: v for k, v in kwargs.items() if k != "tau"}
    return kwargs
