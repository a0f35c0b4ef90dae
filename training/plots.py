"""Plots of training and flights (matplotlib, headless): score curves and 3-D trajectories."""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")  # no display on the project's machines
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from modpilot.companion.geometry import ned_offset_m  # noqa: E402

# light blue = Module #1, blue = #2, then a plan's further modules
PHASE_COLOURS = ("#7fc8f8", "#1f4e9c", "#2a9d8f", "#e9c46a", "#f4a261", "#8e44ad")


def _save(fig, out: str | Path) -> Path:
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def read_episodes(path: str | Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def rolling(values: Sequence[float], window: int) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if len(v) == 0:
        return v
    window = max(1, min(window, len(v)))
    kernel = np.ones(window) / window
    head = np.array([v[: i + 1].mean() for i in range(window - 1)])
    return np.concatenate([head, np.convolve(v, kernel, mode="valid")])


def score_curves(runs: dict[str, str | Path], out: str | Path, title: str = "",
                 success_score: float | None = None, window: int = 20) -> Path:
    """Score per episode (faint) and its rolling mean, one line per run; success rate below."""
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1.4]})
    for label, path in runs.items():
        rows = read_episodes(path)
        if not rows:
            continue
        ep = [int(r["episode"]) for r in rows]
        score = [float(r["score"]) for r in rows]
        success = [1.0 if r["success"] == "True" else 0.0 for r in rows]
        line, = ax.plot(ep, rolling(score, window), label=f"{label} (mean of {window})")
        ax.plot(ep, score, color=line.get_color(), alpha=0.2, linewidth=0.8)
        ax2.plot(ep, rolling(success, window), color=line.get_color())
    if success_score is not None:
        ax.axhline(success_score, color="grey", linestyle="--", linewidth=1, label=f"R_s = {success_score:g}")
    ax.set_ylabel("episode score")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax2.set_ylabel(f"success rate\n(condition, {window} ep.)")
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_xlabel("training episode")
    ax2.grid(alpha=0.3)
    return _save(fig, out)


def score_spread(runs: dict[str, str | Path], out: str | Path, title: str = "", window: int = 20) -> Path:
    """Several seeds of one experiment: each seed's rolling score (faint) and, over the
    episodes all seeds reached, their mean with a band of ± one standard deviation."""
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]})
    curves, successes = [], []
    for label, path in runs.items():
        rows = read_episodes(path) if Path(path).exists() else []
        if not rows:
            continue
        score = rolling([float(r["score"]) for r in rows], window)
        success = rolling([1.0 if r["success"] == "True" else 0.0 for r in rows], window)
        ax.plot(np.arange(1, len(score) + 1), score, linewidth=0.8, alpha=0.35, label=label)
        curves.append(score)
        successes.append(success)
    if curves:
        n = min(len(c) for c in curves)
        ep = np.arange(1, n + 1)
        for axis, data, name in ((ax, curves, "score"), (ax2, successes, "success")):
            stack = np.array([c[:n] for c in data])
            mean, std = stack.mean(axis=0), stack.std(axis=0)
            axis.plot(ep, mean, color="black", linewidth=1.6, label=f"mean of {len(data)} seeds")
            axis.fill_between(ep, mean - std, mean + std, color="grey", alpha=0.3, label="± 1 std")
    ax.set_ylabel(f"episode score (mean of {window})")
    ax.set_title(title if curves else f"{title} (no finished episode yet)")
    if curves:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax2.set_ylabel("success rate\n(condition)")
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_xlabel("training episode")
    ax2.grid(alpha=0.3)
    return _save(fig, out)


def trajectory_3d(trajectories: dict[str, list[dict]], out: str | Path, title: str = "",
                  module_names: Sequence[str] | dict[str, Sequence[str]] = ("Module #1", "Module #2")) -> Path:
    """Own-ship coloured by active module (as the paper's Figures 16 and 18), target in red.

    Each trajectory is a list of samples with ``own_lat_deg``, ``own_lon_deg``, ``own_alt_m``,
    ``tgt_*`` and ``phase`` (``MissionEnv(record=True).trajectory``).
    """
    n = len(trajectories)
    fig = plt.figure(figsize=(6.5 * n, 5.8))
    for k, (label, traj) in enumerate(trajectories.items(), start=1):
        ax = fig.add_subplot(1, n, k, projection="3d")
        names = module_names.get(label, ()) if isinstance(module_names, dict) else module_names
        draw_trajectory_3d(ax, traj, names)
        ax.set_title(label, fontsize=10)
    if title:
        fig.suptitle(title)
    return _save(fig, out)


def draw_trajectory_3d(ax, traj: list[dict], names: Sequence[str], marks: Sequence[tuple[int, str]] = ()) -> None:
    """Own-ship by phase (module colours) and target on one 3-D axes, in km from the start; ``marks``:
    (sample index, label) drawn on the own-ship's path (a plan's items reached)."""
    if traj:
        lat0, lon0, alt0 = traj[0]["own_lat_deg"], traj[0]["own_lon_deg"], 0.0
        own = np.array([ned_offset_m(lat0, lon0, alt0, s["own_lat_deg"], s["own_lon_deg"], s["own_alt_m"])
                        for s in traj]) / 1000.0
        tgt = np.array([ned_offset_m(lat0, lon0, alt0, s["tgt_lat_deg"], s["tgt_lon_deg"], s["tgt_alt_m"])
                        for s in traj]) / 1000.0
        phase = np.array([s.get("phase", 0) for s in traj])
        ax.plot(tgt[:, 1], tgt[:, 0], -tgt[:, 2], color="#d62828", linewidth=1.2, label="target")
        for p in sorted(set(phase.tolist())):
            sel = phase == p
            name = names[p] if p < len(names) else f"phase {p}"
            ax.plot(own[sel, 1], own[sel, 0], -own[sel, 2], color=PHASE_COLOURS[p % len(PHASE_COLOURS)],
                    linewidth=1.6, label=f"UAV, {name}")
        ax.scatter([own[0, 1]], [own[0, 0]], [-own[0, 2]], color="black", s=12, label="start")
        for k, (i, label) in enumerate(marks):
            ax.scatter([own[i, 1]], [own[i, 0]], [-own[i, 2]], color="black", marker="x", s=30,
                       label="item reached" if k == 0 else None)
            ax.text(own[i, 1], own[i, 0], -own[i, 2], f" {label}", fontsize=7)
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_zlabel("altitude (km)")
    ax.legend(fontsize=7, loc="upper left")


def episode_blocks(path: str | Path, block: int = 25) -> list[dict]:
    """Training progress in blocks of ``block`` episodes: success rates and scores."""
    rows = read_episodes(path)
    out = []
    for start in range(0, len(rows), block):
        chunk = rows[start:start + block]
        scores = [float(r["score"]) for r in chunk]
        reasons = [r["reason"] for r in chunk]
        out.append({
            "episodes": f"{start + 1}-{start + len(chunk)}",
            "env_steps": int(chunk[-1]["env_steps"]),
            "wall_min": float(chunk[-1]["wall_s"]) / 60.0,
            "success": reasons.count("success") / len(chunk),
            "score_success": sum(r["score_success"] == "True" for r in chunk) / len(chunk),
            "mean_score": sum(scores) / len(scores),
            "crash": reasons.count("crash"), "overtake": reasons.count("overtake"),
            "timeout": reasons.count("timeout"),
            "zone_km": float(chunk[-1]["zone_km"]), "noise_scale": float(chunk[-1]["noise_scale"]),
        })
    return out


def first_sustained_success(path: str | Path, window: int = 20, rate: float = 0.9) -> int | None:
    """The episode that ends the first ``window`` episodes with at least ``rate`` condition
    successes (how soon a run learned), or None if it never did."""
    success = [r["success"] == "True" for r in read_episodes(path)]
    for end in range(window, len(success) + 1):
        if sum(success[end - window:end]) >= rate * window:
            return end
    return None


def blocks_markdown(blocks: list[dict]) -> str:
    lines = ["| episodes | env steps | wall (min) | success (condition) | success (score >= R_s) | "
             "mean score | crash / overtake / timeout | zone T (km) | noise N |",
             "|---|---|---|---|---|---|---|---|---|"]
    for b in blocks:
        lines.append(f"| {b['episodes']} | {b['env_steps']:,} | {b['wall_min']:.1f} | {b['success']:.0%} | "
                     f"{b['score_success']:.0%} | {b['mean_score']:.1f} | {b['crash']} / {b['overtake']} / "
                     f"{b['timeout']} | {b['zone_km']:.2f} | {b['noise_scale']:g} |")
    return "\n".join(lines)


def evaluation_curves(runs: dict[str, str | Path], out: str | Path, title: str = "",
                      baseline: tuple[str, float] | None = None) -> Path:
    """Deterministic evaluation success (``RUN/evaluations.csv``) against CPU-hours, one line per run: how
    learners are compared (the CPU of every process a run used; its evaluations' flights counted in).
    ``baseline``: (label, success) drawn as a level line, e.g. the guidance law on the same seeds."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for label, run in runs.items():
        rows = read_episodes(Path(run) / "evaluations.csv")
        if not rows:
            continue
        hours = [float(r["process_cpu_minutes"]) / 60.0 for r in rows]
        ax.plot(hours, [float(r["success"]) for r in rows], marker="o", markersize=3, label=label)
    if baseline is not None:
        ax.axhline(baseline[1], color="grey", linestyle="--", linewidth=1, label=baseline[0])
    ax.set_xlabel("CPU-hours (every process of the run)")
    ax.set_ylabel("success, deterministic evaluation")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out)


def evaluations_markdown(runs: dict[str, str | Path]) -> str:
    """Each run's evaluations as one Markdown table: run, env steps, CPU-hours, success, failures by kind."""
    lines = ["| run | evaluation | env steps | CPU-hours | success | crash | overtake | near miss | timeout |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, run in runs.items():
        for r in read_episodes(Path(run) / "evaluations.csv"):
            lines.append(f"| {label} | {r['evaluation']} | {int(r['env_steps']):,} | "
                         f"{float(r['process_cpu_minutes']) / 60.0:.2f} | {float(r['success']):.0%} | {r['crash']} | "
                         f"{r['overtake']} | {r['near_miss']} | {r['timeout']} |")
    return "\n".join(lines)
