"""``modpilot plot``: one picture of one flight -- the 3-D trajectories (own-ship coloured by
the active module, as the paper's Figures 16 and 18; target in red; a plan's items reached marked
``#seq``) beside time series of altitude, airspeed, D, AA, HCA and the four controls."""
from __future__ import annotations

import math
from pathlib import Path

from modpilot.training.plots import PHASE_COLOURS, _save, draw_trajectory_3d, plt

from .records import Flight

FIGSIZE_IN = (15.0, 8.0)
DPI = 110  # training.plots._save: 15 x 8 in -> 1650 x 880 px

PANELS = (  # (title, [(sample field, label, scale)], unit)
    ("altitude", [("own_alt_m", "UAV", 1.0), ("tgt_alt_m", "target", 1.0)], "m"),
    ("airspeed", [("tas_mps", "UAV true airspeed", 1.0)], "m/s"),
    ("distance D", [("D_m", "D", 0.001)], "km"),
    ("aspect angle AA", [("AA_deg", "AA", 1.0)], "deg"),
    ("heading cross angle HCA", [("HCA_deg", "HCA", 1.0)], "deg"),
    ("controls", [("aileron", "aileron", 1.0), ("elevator", "elevator", 1.0),
                  ("rudder", "rudder", 1.0), ("throttle", "throttle", 1.0)], "normalised"),
)


def plot_flight(flight: Flight, out: str | Path, title: str | None = None) -> Path:
    return _save(flight_figure(flight, title), out)


def flight_figure(flight: Flight, title: str | None = None):
    """The figure of :func:`plot_flight`: axes 0 is the 3-D view, 1..6 the PANELS in order."""
    fig = plt.figure(figsize=FIGSIZE_IN)
    grid = fig.add_gridspec(3, 4)
    ax3d = fig.add_subplot(grid[:, :2], projection="3d")
    t = flight.series("t_s")
    # a plan's items reached, on the own-ship's path at the first sample at or after each
    marks = [(min(range(len(t)), key=lambda i: abs(t[i] - r["t_s"])), f"#{r['seq']}") for r in flight.reached] \
        if t else []
    draw_trajectory_3d(ax3d, flight.samples, flight.names, marks)
    t0 = t[0] if t else 0.0
    t = [x - t0 for x in t]
    phases = flight.series("phase")
    handovers = [t[i] for i in range(1, len(phases)) if phases[i] != phases[i - 1]]
    for k, (name, lines, unit) in enumerate(PANELS):
        ax = fig.add_subplot(grid[k // 2, 2 + k % 2])
        drawn = 0
        for key, label, scale in lines:
            if flight.has(key):
                drawn += 1
                ax.plot(t, [v * scale if v is not None else math.nan for v in flight.series(key)],
                        linewidth=1.0, label=label)
        for h in handovers:
            ax.axvline(h, color=PHASE_COLOURS[1], linestyle=":", linewidth=1.0)
        if t:
            ax.set_xlim(0.0, max(t[-1], 1e-3))
        ax.set_title(f"{name} ({unit})", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if drawn > 1:
            ax.legend(fontsize=6)
        if k >= 4:
            ax.set_xlabel("time (s)", fontsize=8)
    fig.suptitle(title if title is not None else (flight.label or Path(flight.source).name))
    return fig
