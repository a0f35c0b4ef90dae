"""Evaluate a module, or a chain of modules, deterministically on K seeded noisy starts.

A chain of single-mission modules (Module #1 -> Module #2) flies the missions in order:
the active module is the one of the current phase, and the handover happens at the
first mission's success condition, as in the companion. A module trained on a combined
mission (the single network of Experiment 3-2) flies every phase itself.

Every episode runs in a fresh environment with seed ``seed + i``, so each result depends
on its own seed only (bit-for-bit reproducible, whatever was evaluated before).
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from companion.missions import REASONS
from companion.policy import Policy

from .env import MissionEnv
from .modules import ModuleError

DEFAULT_NOISE_SCALE = 10.0  # the start noise of Table 4 x 10 (e.g. u +-20 ft/s, altitude +-50 ft)


@dataclass
class EvalReport:
    modules: list[str]
    aircraft: str
    missions: list[str]
    episodes: int
    seed: int
    noise_scale: float
    alt_offset_ft: float
    min_score: float
    max_score: float
    mean_score: float
    success_rate: float  # condition-based: the episode ended by the final success condition
    score_success_rate: float  # score-based: episode score >= R_s (summed over the missions)
    reasons: dict[str, int]
    handover_rate: float
    mean_final_distance_km: float
    rows: list[dict] = field(default_factory=list)
    trajectories: list[list[dict]] = field(default_factory=list, repr=False)

    def to_dict(self, with_rows: bool = True) -> dict:
        d = asdict(self)
        d.pop("trajectories")
        if isinstance(d["handover_rate"], float) and math.isnan(d["handover_rate"]):
            d["handover_rate"] = None  # JSON has no NaN: no handover in a one-mission evaluation
        if not with_rows:
            d.pop("rows")
        return d


def evaluate(modules: list[str | Path], episodes: int = 100, seed: int = 0,
             noise_scale: float = DEFAULT_NOISE_SCALE, alt_offset_ft: float = 0.0,
             record: bool = False, reward: str | None = None, on_episode=None) -> EvalReport:
    """``on_episode(row)`` is called after each episode (progress display)."""
    if not modules:
        raise ModuleError("evaluate needs at least one module folder")
    if episodes <= 0:
        raise ValueError(f"episodes={episodes!r}: expected a positive count")
    # The companion's Policy: SB3's actor called directly, the same actions as
    # ``predict(deterministic=True)`` (tested) at a fraction of its per-call overhead.
    loaded = [(policy, policy.contract) for policy in (Policy(m) for m in modules)]
    aircraft = {c.aircraft for _, c in loaded}
    if len(aircraft) != 1:
        raise ModuleError(f"modules of a chain must fly one aircraft, got {sorted(aircraft)}")
    missions = [m for _, c in loaded for m in c.missions]
    # Policy of each phase: a chain gives one module per phase; one module may fly them all.
    phase_policy = [model for model, c in loaded for _ in c.missions]
    reward = reward or loaded[-1][1].reward
    rows, trajectories = [], []
    for i in range(episodes):
        env = MissionEnv(loaded[0][1].aircraft, missions, reward=reward,
                         noise_scale=noise_scale, alt_offset_ft=alt_offset_ft, record=record,
                         reference="mission" if len(loaded) > 1 else "flight")  # a chain: as the companion
        obs, info = env.reset(seed=seed + i)
        handed_over = False
        while True:
            action = phase_policy[env.phase].act(obs)
            obs, _, terminated, truncated, info = env.step(action)
            handed_over |= bool(info.get("handover"))
            if terminated or truncated:
                break
        rows.append({"episode": i, "seed": seed + i, "score": info["score"], "reason": info["reason"],
                     "success": info["success"], "score_success": info["score_success"],
                     "phase": info["phase"], "handover": handed_over or info["phase"] > 0,
                     "steps": info["steps"], "D_km": info["D_km"], "AA_deg": info["AA_deg"],
                     "HCA_deg": info["HCA_deg"]})
        if record:
            trajectories.append(env.trajectory)
        env.close()
        if on_episode is not None:
            on_episode(rows[-1])
    scores = np.array([r["score"] for r in rows])
    reasons = Counter(r["reason"] for r in rows)
    return EvalReport(
        modules=[str(m) for m in modules], aircraft=loaded[0][1].aircraft, missions=missions,
        episodes=episodes, seed=seed, noise_scale=noise_scale, alt_offset_ft=alt_offset_ft,
        min_score=float(scores.min()), max_score=float(scores.max()), mean_score=float(scores.mean()),
        success_rate=sum(r["success"] for r in rows) / episodes,
        score_success_rate=sum(r["score_success"] for r in rows) / episodes,
        reasons={k: reasons.get(k, 0) for k in REASONS},
        handover_rate=sum(r["handover"] for r in rows) / episodes if len(missions) > 1 else math.nan,
        mean_final_distance_km=float(np.mean([r["D_km"] for r in rows])),
        rows=rows, trajectories=trajectories,
    )
