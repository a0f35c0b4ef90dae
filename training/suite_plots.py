"""The picture of a suite: per condition, how each pilot's flights ended and how well they held."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display on the project's machines
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .plots import _save  # noqa: E402

OUTCOMES = (("success", "#2a9d8f"), ("crash", "#d62828"), ("overtake", "#f4a261"),
            ("near_miss", "#7b2cbf"), ("timeout", "#adb5bd"))


def suite_chart(results: list[dict], out: str | Path, title: str = "") -> Path:
    """One pilot: stacked bars of outcomes per condition. Several: a success grid (conditions x pilots)."""
    if len(results) > 1:
        return success_grid(results, out, title)
    return outcome_bars(results, out, title)


def success_grid(results: list[dict], out: str | Path, title: str = "") -> Path:
    """Success per condition (rows) and pilot (columns), the held share beneath each figure."""
    conditions = _conditions(results)
    grid = np.full((len(conditions), len(results)), np.nan)
    held = np.full_like(grid, np.nan)
    for j, result in enumerate(results):
        for row in result["rows"]:
            i = conditions.index(row["condition"])
            grid[i, j] = row["success"]
            held[i, j] = np.nan if row["hold_share"] is None else row["hold_share"]
    fig, ax = plt.subplots(figsize=(2.0 + 1.6 * len(results), 0.32 * len(conditions) + 1.6))
    ax.imshow(grid, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    for i in range(len(conditions)):
        for j in range(len(results)):
            if np.isnan(grid[i, j]):
                continue
            text = f"{grid[i, j]:.0%}" + ("" if np.isnan(held[i, j]) else f" ({held[i, j]:.0%})")
            ax.text(j, i, text, ha="center", va="center", fontsize=7)
    ax.set_yticks(range(len(conditions)), conditions, fontsize=7)
    ax.set_xticks(range(len(results)), [f"{r['pilot']}\n{r['aircraft']}" for r in results], fontsize=7)
    ax.xaxis.tick_top()
    ax.set_title(title or f"suite {results[0]['suite']}: success (share of the 60 s after it held)", fontsize=9,
                 pad=28)
    return _save(fig, out)


def _conditions(results: list[dict]) -> list[str]:
    conditions: list[str] = []
    for result in results:
        for row in result["rows"]:
            if row["condition"] not in conditions:
                conditions.append(row["condition"])
    return conditions


def outcome_bars(results: list[dict], out: str | Path, title: str = "") -> Path:
    """Stacked bars of outcomes per condition, one bar per pilot; a tick for the held share."""
    conditions = _conditions(results)
    n_pilots = max(1, len(results))
    height = 0.8 / n_pilots
    fig, ax = plt.subplots(figsize=(10, 0.45 * len(conditions) * max(1, n_pilots * 0.6) + 1.5))
    y0 = np.arange(len(conditions))[::-1]
    for p, result in enumerate(results):
        rows = {r["condition"]: r for r in result["rows"]}
        y = y0 + (n_pilots - 1) / 2 * height - p * height
        left = np.zeros(len(conditions))
        for outcome, colour in OUTCOMES:
            share = np.array([_share(rows.get(c), outcome) for c in conditions])
            ax.barh(y, share, height * 0.9, left=left, color=colour, alpha=1.0 - 0.25 * (p % 2),
                    label=outcome.replace("_", " ") if p == 0 else None, edgecolor="white", linewidth=0.5)
            left += share
        held = np.array([rows[c]["hold_share"] if c in rows and rows[c]["hold_share"] is not None else np.nan
                         for c in conditions], dtype=float)
        ax.plot(held, y, "k|", markersize=9, label="held after success" if p == 0 else None)
        for yy, c in zip(y, conditions):
            if c in rows and n_pilots > 1:
                ax.text(1.01, yy, result["pilot"], va="center", fontsize=7)
    ax.set_yticks(y0, conditions, fontsize=8)
    ax.set_xlim(0, 1.0)
    ax.set_xlabel("share of episodes (bars) · share of the window after success with the condition held (|)")
    ax.set_title(title or f"suite {results[0]['suite']}: " + ", ".join(r["pilot"] for r in results), fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12 if len(conditions) > 8 else -0.25), ncol=6,
              fontsize=8, frameon=False)
    return _save(fig, out)


def _share(row: dict | None, outcome: str) -> float:
    if row is None or not row["episodes"]:
        return 0.0
    if outcome == "success":
        return row["success"]
    return row[outcome] / row["episodes"]
