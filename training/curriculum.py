"""Curriculum learning and start noise: the paper's Algorithm 2, as an SB3 callback.

Algorithm 2, per episode::

    IF T > G:  I <- I + noise * N;  T <- T - delta * N       (before the episode)
    ...fly the episode, score R...
    IF R >= R_s:  N <- N + 1                                  (after it)

Our reading of its ambiguities (tested in ``tests/training/test_curriculum.py``):

* **Noise does not accumulate.** ``I + noise * N`` is read as "the nominal start plus
  noise of amplitude N": each episode draws ``U(lo, hi) * N`` afresh around the nominal
  start (``sitl.scenario``), rather than letting I random-walk away from the mission.
* **T stops at G.** The zone shrinks by ``delta * N`` per episode but never below G.
* **Once T reaches G, both freeze.** The IF guards both lines: from then on the noise
  scale stays at the N reached at that moment, and the zone stays at G.
* What makes N grow is a choice (``counts``): ``"score"`` counts episodes whose score
  reaches R_s, as the paper does; ``"condition"`` counts episodes that ended by the
  success condition. We train with ``"condition"``: a hands-off tracking flight that
  times out scores 557 >= R_s = 500 under the paper's reward, so the score count would
  narrow the zone for a policy that never reaches it.

``Algorithm2`` is the state machine; the environment holds it (``MissionEnv(curriculum=)``),
asks it for (T, noise scale) at each reset and reports each finished episode's score
before its next reset, so an update takes effect at the very next episode (SB3's vector
env resets an episode before any callback sees its end). ``CurriculumCallback`` logs
``curriculum/T_km``, ``curriculum/N`` and ``curriculum/noise_scale`` through SB3's logger;
the checkpoint callback saves its state beside every checkpoint.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback

from modpilot.companion.missions import Curriculum


@dataclass
class CurriculumState:
    successes: int = 0  # N
    zone_m: float = 0.0  # T
    noise_scale: float = 0.0  # the N applied to the start noise
    episodes: int = 0


class Algorithm2:
    """Success counter, target zone and start-noise scale of one training run."""

    def __init__(self, params: Curriculum, state: CurriculumState | None = None, enabled: bool = True,
                 counts: str = "score"):
        if counts not in ("score", "condition"):
            raise ValueError(f"counts={counts!r}: expected 'score' or 'condition'")
        self.params = params
        self.enabled = enabled
        self.counts = counts
        self.state = state or CurriculumState(zone_m=params.zone_start_m if enabled else params.goal_m)

    def next_episode(self) -> tuple[float, float]:
        """(T in m, noise scale) for the episode about to start; narrows T while T > G."""
        s, p = self.state, self.params
        if self.enabled and s.zone_m > p.goal_m:
            s.noise_scale = float(s.successes)
            s.zone_m = max(p.goal_m, s.zone_m - p.zone_step_m * s.successes)
        return s.zone_m, s.noise_scale

    def episode_end(self, score: float, success: bool) -> None:
        """Count the finished episode: ``score`` its total reward, ``success`` its condition."""
        self.state.episodes += 1
        if (score >= self.params.success_score) if self.counts == "score" else success:
            self.state.successes += 1

    def save(self, path: Path) -> None:
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(asdict(self.state), indent=2))
        tmp.replace(path)

    @staticmethod
    def load_state(path: Path) -> CurriculumState:
        try:
            return CurriculumState(**json.loads(path.read_text()))
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(f"corrupt curriculum state {path}: {exc}") from exc


class CurriculumCallback(BaseCallback):
    """Logs the run's ``Algorithm2`` state through SB3's logger at every episode end."""

    def __init__(self, algorithm: Algorithm2, verbose: int = 0):
        super().__init__(verbose)
        self.algorithm = algorithm

    def _on_step(self) -> bool:
        if any(self.locals.get("dones", ())):
            s = self.algorithm.state
            self.logger.record("curriculum/T_km", s.zone_m / 1000.0)
            self.logger.record("curriculum/N", s.successes)
            self.logger.record("curriculum/noise_scale", s.noise_scale)
        return True
