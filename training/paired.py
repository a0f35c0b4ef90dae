"""Two pilots compared flight by flight on the same seeds: the paired difference and its interval.

Two suite results (``modpilot suite --out``, the same suite and seeds) hold, for each condition,
the flights of each pilot on seeds ``SEED + 1000 c + i``: flight i of pilot A and flight i of pilot
B started from the same draw of the family (the starts, the target, the air, the link). Pairing
them removes the draw's variance from the comparison (``shared/LEARNING.md``, "Judging a small
gain"): near 98 % success, +1 point needs >= 2,000 flights unpaired, far fewer paired.

For each condition and overall:

* **the paired difference** in success, B - A, in points, with its 95 % interval from a paired
  bootstrap (``BOOTSTRAP_SAMPLES`` resamples of the pairs, stratified by condition for the
  overall figure; percentiles, seeded: the same files give the same interval);
* **McNemar's exact test** on the discordant pairs (b: A succeeded and B failed; c: the
  reverse): the two-sided binomial p-value of min(b, c) in b + c draws at 1/2;
* beside it, on the flights **both** pilots succeeded (the ties), the medians of time to
  success, share of the window held after it, closest approach after it, control effort
  (stick travel per second) and fuel, A then B.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from statistics import median

import numpy as np

BOOTSTRAP_SAMPLES = 10_000
BOOTSTRAP_SEED = 0
# on the flights both pilots succeeded: (row field, column, format of one median)
TIE_FIELDS = (("time_to_success_s", "t succ (s)", "{:.0f}"), ("hold_share", "held", "{:.0%}"),
              ("closest_after_success_m", "closest (m)", "{:.0f}"), ("stick_rate_per_s", "stick/s", "{:.2f}"),
              ("fuel_used_kg", "fuel (kg)", "{:.1f}"))


class PairingError(ValueError):
    """Two suite results that cannot be paired (another suite, seed, aircraft, or no flights kept)."""


def _episodes(result: dict, where: str) -> dict[str, dict[int, dict]]:
    if "episodes" not in result:
        raise PairingError(f"{where}: its suite.json holds no flights (written by an older modpilot suite?)")
    return {name: {row["seed"]: row for row in rows} for name, rows in result["episodes"].items()}


def pair(a: dict, b: dict, where_a: str = "A", where_b: str = "B") -> dict[str, list[tuple[dict, dict]]]:
    """The flights of ``a`` and ``b`` paired by condition and seed (conditions both flew, in ``a``'s order)."""
    for key in ("suite", "seed"):
        if a.get(key) != b.get(key):
            raise PairingError(f"{where_a} and {where_b}: {key} {a.get(key)!r} and {b.get(key)!r}; paired flights "
                               "need the same suite flown from the same --seed")
    ea, eb = _episodes(a, where_a), _episodes(b, where_b)
    pairs = {}
    for name, flights in ea.items():
        if name not in eb:
            continue
        seeds = sorted(set(flights) & set(eb[name]))
        if seeds:
            pairs[name] = [(flights[s], eb[name][s]) for s in seeds]
    if not pairs:
        raise PairingError(f"{where_a} and {where_b}: no condition flown on the same seeds by both")
    return pairs


def mcnemar_p(b: int, c: int) -> float:
    """McNemar's exact two-sided p-value: discordant pairs b (A only) and c (B only), binomial at 1/2."""
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def bootstrap_interval(strata: Sequence[np.ndarray], samples: int = BOOTSTRAP_SAMPLES,
                       seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """95 % percentile interval of the mean paired difference (each stratum's pairs resampled within it,
    the strata weighted by their flights)."""
    rng = np.random.default_rng(seed)
    total = sum(len(d) for d in strata)
    means = np.zeros(samples)
    for d in strata:
        picks = rng.integers(0, len(d), size=(samples, len(d)))
        means += d[picks].sum(axis=1)
    means /= total
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def _ties(pairs: list[tuple[dict, dict]]) -> dict:
    both = [(x, y) for x, y in pairs if x["success"] and y["success"]]
    out = {"ties": len(both)}
    for key, _, _ in TIE_FIELDS:
        xs = [x.get(key) for x, _ in both if x.get(key) is not None]
        ys = [y.get(key) for _, y in both if y.get(key) is not None]
        out[key] = (median(xs) if xs else None, median(ys) if ys else None)
    return out


def _differences(pairs: list[tuple[dict, dict]]) -> np.ndarray:
    return np.array([float(y["success"]) - float(x["success"]) for x, y in pairs])


def compare(pairs: list[tuple[dict, dict]], strata: list[list[tuple[dict, dict]]] | None = None) -> dict:
    """One condition's (or the whole suite's) paired figures; ``strata``: the pairs split by condition, for a
    bootstrap that resamples within each (default: one stratum)."""
    d = _differences(pairs)
    b = sum(1 for x, y in pairs if x["success"] and not y["success"])
    c = sum(1 for x, y in pairs if y["success"] and not x["success"])
    low, high = bootstrap_interval([_differences(p) for p in strata] if strata else [d])
    return {"flights": len(pairs), "a": sum(x["success"] for x, _ in pairs) / len(pairs),
            "b": sum(y["success"] for _, y in pairs) / len(pairs), "difference": float(d.mean()),
            "interval": (low, high), "a_only": b, "b_only": c, "mcnemar_p": mcnemar_p(b, c), **_ties(pairs)}


def compare_results(a: dict, b: dict, where_a: str = "A", where_b: str = "B") -> dict:
    """Every condition both flew, and the whole suite (bootstrap stratified by condition)."""
    pairs = pair(a, b, where_a, where_b)
    rows = {name: compare(p) for name, p in pairs.items()}
    whole = compare([x for p in pairs.values() for x in p], strata=list(pairs.values()))
    return {"suite": a["suite"], "seed": a["seed"], "a": a["pilot"], "b": b["pilot"],
            "aircraft": (a.get("aircraft"), b.get("aircraft")), "conditions": rows, "overall": whole}


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _points(x: float) -> str:
    return f"{100 * x:+.1f}"


def _tie_cell(medians: tuple, fmt: str) -> str:
    return " / ".join("–" if v is None else fmt.format(v) for v in medians)


def paired_markdown(comparison: dict) -> str:
    """The paired table: one row per condition and the overall one."""
    head = (f"**paired: {comparison['b']} (B) against {comparison['a']} (A)** -- suite {comparison['suite']}, "
            f"seed {comparison['seed']}; B - A in points with its 95 % paired-bootstrap interval; McNemar's "
            "exact p on the discordant flights; the last columns on the flights both succeeded (A / B)\n\n")
    cols = ["condition", "flights", "A", "B", "B - A", "95 %", "A only", "B only", "McNemar p", "ties"]
    cols += [label + " A / B" for _, label, _ in TIE_FIELDS]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]

    def line(name: str, r: dict, bold: bool = False) -> str:
        low, high = r["interval"]
        cells = [name, str(r["flights"]), _pct(r["a"]), _pct(r["b"]), _points(r["difference"]),
                 f"{_points(low)} to {_points(high)}", str(r["a_only"]), str(r["b_only"]), f"{r['mcnemar_p']:.3g}",
                 str(r["ties"])]
        cells += [_tie_cell(r[key], fmt) for key, _, fmt in TIE_FIELDS]
        if bold:
            cells = [f"**{c}**" for c in cells]
        return "| " + " | ".join(cells) + " |"

    for name, r in comparison["conditions"].items():
        lines.append(line(name, r))
    lines.append(line("overall", comparison["overall"], bold=True))
    return head + "\n".join(lines)


__all__ = ["PairingError", "bootstrap_interval", "compare", "compare_results", "mcnemar_p", "pair",
           "paired_markdown"]
