"""Evaluation suites: a battery of named conditions, each a scenario, missions and a count.

A suite file (``training/suites/*.toml`` ship: ``generalist``, ``robust``, ``paper``; copy one and
pass its path) holds defaults and ``[[conditions]]``::

    name = "generalist"
    episodes = 20                # per condition, unless the condition says otherwise
    after_success_s = 60         # keep flying after the success: does the condition hold?

    [[conditions]]
    name = "track: left turn"
    missions = ["track-hold"]    # one, or a chain's sequence (approach-hold, track-hold)
    scenario = "track-any"       # a shipped scenario or a .toml path ...
    [conditions.overrides.target]          # ... with these fields deep-merged into it
    segments = [{ duration_s = 600, turn_rate_deg_s = [-3, -1], climb_rate_fps = 0, speed_fps = [250, 450] }]
    [conditions.sensor]                    # optional: noisy, delayed telemetry (training.sensing)
    delay_steps = 1
    # or, instead: the link drawn per flight (sitl.link_spec; docs/scenarios.md)
    # [conditions.link]
    # own_delay_s = [0.0, 1.0]
    # target_report_hz = [1.0, 2.0]

``unset = ["target.heading_deg"]`` removes a field of the base scenario before the merge
(to place the target by ``aspect_deg`` instead). Other condition fields: ``aircraft`` (a name, or ``"other"``: the UAV type the pilot was
*not* trained on), ``alt_offset_ft`` (the own-ship's start shifted, Experiment 4),
``noise`` (Table 4's start noise scale N, default 0: the scenario's ranges are the
spread), ``episodes``. Unknown fields are errors.

Which pilot flies a condition: a condition of one mission is flown by the module of the
pilot set made for that mission kind (a chain's approach module flies the approach
conditions); a condition of several missions by the chain whose kinds match. Conditions
no given module can fly are listed as skipped. Baselines (``pursuit``, ``hands-off``)
fly every condition.

Episode ``i`` of a condition uses seed ``seed + i``; each result depends on its seed
only, so a suite is deterministic for a seed whatever the number of worker processes.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from modpilot.companion.missions import REASONS, load_mission
from modpilot.datafiles import named_toml, read_toml, toml_names
from modpilot.sitl.scenario import parse_scenario, scenario_data

from .sensing import LinkFamily, SensorModel, parse_link

SUITE_DIR = Path(__file__).resolve().parent / "suites"
AIRCRAFT_TYPES = ("uav_type1", "uav_type2")
_CONDITION_KEYS = {"name", "missions", "scenario", "overrides", "unset", "sensor", "link", "aircraft",
                   "alt_offset_ft", "noise", "episodes", "description"}
_SUITE_KEYS = {"name", "description", "episodes", "after_success_s", "conditions"}


class SuiteError(ValueError):
    """A suite name that does not exist, or a suite file with a bad field."""


@dataclass(frozen=True)
class Condition:
    name: str
    missions: tuple[str, ...]
    scenario: str
    overrides: dict = field(default_factory=dict)
    unset: tuple[str, ...] = ()  # dotted fields removed from the scenario first (e.g. target.heading_deg)
    sensor: SensorModel = field(default_factory=SensorModel)
    link: LinkFamily | None = None  # [conditions.link]: drawn per flight, instead of the sensor
    aircraft: str | None = None  # None: the pilot's own; "other": the type it was not trained on
    alt_offset_ft: float = 0.0
    noise: float = 0.0
    episodes: int = 20
    description: str = ""

    @property
    def telemetry(self) -> LinkFamily | SensorModel:
        """What the pilot's telemetry goes through (``MissionEnv(sensor=...)``): the link, or the sensor."""
        return self.link if self.link is not None else self.sensor

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(load_mission(m).kind for m in self.missions)

    def scenario_dict(self) -> dict:
        """The scenario's TOML data, ``unset`` fields removed, the overrides deep-merged in."""
        data = scenario_data(self.scenario)
        for dotted in self.unset:
            *tables, key = dotted.split(".")
            table = data
            for name in tables:
                table = table.get(name, {})
            if not isinstance(table, dict) or key not in table:
                raise SuiteError(f"condition {self.name!r}: unset {dotted!r}: no such field in scenario "
                                 f"{self.scenario!r}")
            del table[key]
        return deep_merge(data, self.overrides)

    def build_scenario(self, source: str):
        return parse_scenario(self.scenario_dict(), source)


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    after_success_s: float
    conditions: tuple[Condition, ...]
    source: str = ""


def deep_merge(base: dict, overrides: dict) -> dict:
    """``base`` with ``overrides`` merged in: tables merge key by key, anything else replaces."""
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def available_suites() -> list[str]:
    return toml_names(SUITE_DIR)


def load_suite(name_or_path: str | Path, episodes: int | None = None) -> Suite:
    """A shipped suite by name or a suite file; ``episodes`` replaces every condition's count."""
    path = named_toml(name_or_path, SUITE_DIR, "suite", SuiteError)
    data = read_toml(path, "suite", SuiteError)
    if data.get("kind") == "plans":  # training.plan_suite's: random mission plans, not missions
        raise SuiteError(f"{path} is a plan suite (kind = \"plans\"): fly it with `modpilot plan-suite --suite "
                         f"{Path(path).stem}`")
    return _parse(data, str(path), episodes)


def _parse(data: dict, source: str, episodes: int | None) -> Suite:
    unknown = sorted(set(data) - _SUITE_KEYS)
    if unknown:
        raise SuiteError(f"{source}: unknown field(s) {unknown}; expected among {sorted(_SUITE_KEYS)}")
    entries = data.get("conditions")
    if not isinstance(entries, list) or not entries:
        raise SuiteError(f"{source}: expected one or more [[conditions]]")
    default_episodes = episodes or data.get("episodes", 20)
    conditions = []
    for i, c in enumerate(entries):
        where = f"{source}: conditions[{i}]"
        unknown = sorted(set(c) - _CONDITION_KEYS)
        if unknown:
            raise SuiteError(f"{where}: unknown field(s) {unknown}; expected among {sorted(_CONDITION_KEYS)}")
        missing = sorted({"name", "missions", "scenario"} - set(c))
        if missing:
            raise SuiteError(f"{where}: missing field(s) {missing}")
        missions = c["missions"]
        if isinstance(missions, str):
            missions = [missions]
        if "sensor" in c and "link" in c:
            raise SuiteError(f"{where} ({c['name']!r}): [conditions.sensor] and [conditions.link]: expected one of "
                             "them (the link can say all the sensor says: delays, and noise as a grade)")
        try:  # the link's errors name the file, the condition and the field themselves
            link = parse_link(c["link"], f"{where} ({c['name']!r})", "conditions.link.") if "link" in c else None
        except ValueError as exc:
            raise SuiteError(str(exc)) from exc
        try:
            sensor = SensorModel.from_dict(c.get("sensor", {}), f"{where}.sensor")
            for m in missions:
                load_mission(m)
        except ValueError as exc:
            raise SuiteError(f"{where} ({c['name']!r}): {exc}") from exc
        aircraft = c.get("aircraft")
        if aircraft not in (None, "other", *AIRCRAFT_TYPES):
            raise SuiteError(f"{where}: aircraft = {aircraft!r}: expected 'other' or one of {AIRCRAFT_TYPES}")
        condition = Condition(
            name=c["name"], missions=tuple(missions), scenario=c["scenario"], overrides=c.get("overrides", {}),
            unset=tuple(c.get("unset", ())),
            sensor=sensor, link=link, aircraft=aircraft, alt_offset_ft=float(c.get("alt_offset_ft", 0.0)),
            noise=float(c.get("noise", 0.0)), episodes=int(episodes or c.get("episodes", default_episodes)),
            description=c.get("description", ""))
        try:
            condition.build_scenario(f"{where} ({c['name']!r})")  # a bad override fails now, not mid-suite
        except ValueError as exc:
            raise SuiteError(str(exc)) from exc
        conditions.append(condition)
    names = [c.name for c in conditions]
    if len(set(names)) != len(names):
        raise SuiteError(f"{source}: condition names must be unique, got {names}")
    return Suite(name=data.get("name", Path(source).stem), description=data.get("description", ""),
                 after_success_s=float(data.get("after_success_s", 60.0)), conditions=tuple(conditions),
                 source=source)


# --------------------------------------------------------------------------- summaries
def _median(values) -> float:
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.median(values)) if values else math.nan


def _mean(values) -> float:
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.mean(values)) if values else math.nan


WILSON_Z = 1.959964  # the 95 % two-sided normal quantile


def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """The Wilson score interval of a success share (Wilson 1927): honest at 0 % and 100 % and for
    the 10-20 flights of a suite condition, where the normal approximation is not."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def interval_text(row: dict) -> str:
    """'80-96 %': a row's 95 % Wilson interval of success ('' for rows saved before it was recorded)."""
    low, high = row.get("success_low"), row.get("success_high")
    if low is None or high is None or math.isnan(low):
        return ""
    return f"{low * 100:.0f}-{high * 100:.0f} %"


def summarise(condition: Condition, rows: list[dict], pilot: str, aircraft: str) -> dict:
    """One table row of a condition: success, failures, and what separates good pilots."""
    n = len(rows)
    reasons = {r: sum(row["reason"] == r for row in rows) for r in REASONS}
    successes = [row for row in rows if row["success"]]
    return {
        "condition": condition.name, "pilot": pilot, "aircraft": aircraft, "missions": list(condition.missions),
        "episodes": n, "success": len(successes) / n if n else math.nan,
        **dict(zip(("success_low", "success_high"), wilson_interval(len(successes), n))),
        **{r: reasons[r] for r in REASONS if r != "success"},
        "time_to_success_s": _median(r["time_to_success_s"] for r in successes),
        "hold_share": _mean(r.get("hold_share") for r in successes),
        "closest_after_success_m": _median(r.get("closest_after_success_m") for r in successes),
        "final_D_km": _median(r["D_km"] for r in rows),
        "final_AA_deg": _median(r["AA_deg"] for r in rows),
        "final_dz_m": _median(abs(r["dz_m"]) for r in rows if r.get("dz_m") is not None),
        "stick_rate_per_s": _mean(r["stick_rate_per_s"] for r in rows),
        "fuel_used_kg": _median(r["fuel_used_kg"] for r in successes),
    }


def overall(rows: list[dict]) -> dict:
    """Every condition's episodes pooled."""
    episodes = sum(r["episodes"] for r in rows)
    won = sum(r["success"] * r["episodes"] for r in rows if not math.isnan(r["success"]))
    low, high = wilson_interval(round(won), episodes)
    return {"episodes": episodes, "success": won / episodes if episodes else math.nan,
            "success_low": low, "success_high": high,
            "worst_condition": min(rows, key=lambda r: r["success"])["condition"] if rows else None,
            "crash": sum(r["crash"] for r in rows)}


Progress = Callable[[str, dict], None]


def other_aircraft(aircraft: str) -> str:
    if aircraft not in AIRCRAFT_TYPES:
        raise SuiteError(f"'other' aircraft of {aircraft!r}: expected a pilot made for one of {AIRCRAFT_TYPES}")
    return AIRCRAFT_TYPES[1 - AIRCRAFT_TYPES.index(aircraft)]


def condition_aircraft(condition: Condition, own: str) -> str:
    if condition.aircraft is None:
        return own
    return other_aircraft(own) if condition.aircraft == "other" else condition.aircraft


def seeds_of(condition_index: int, seed: int) -> int:
    """The first seed of condition ``condition_index``: conditions never share a seed."""
    return seed + 1000 * condition_index


def table_columns() -> Sequence[tuple[str, str, str]]:
    """(key, header, format) of a suite table's columns."""
    return (("condition", "condition", "s"), ("episodes", "n", "d"), ("success", "success", "%"),
            ("success_interval", "95 % (Wilson)", "s"),
            ("crash", "crash", "d"), ("overtake", "overt.", "d"), ("near_miss", "near", "d"),
            ("timeout", "t/o", "d"), ("time_to_success_s", "t succ (s)", ".0f"),
            ("hold_share", "held 60 s", "%"), ("closest_after_success_m", "closest (m)", ".0f"),
            ("final_D_km", "D (km)", ".2f"), ("final_AA_deg", "AA (°)", ".0f"), ("final_dz_m", "|dz| (m)", ".0f"),
            ("stick_rate_per_s", "stick/s", ".2f"), ("fuel_used_kg", "fuel (kg)", ".0f"))


def format_cell(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if fmt == "%":
        return f"{value:.0%}"
    return format(value, fmt)


def row_cells(row: dict) -> list[str]:
    """A suite row's cells, in the order of :func:`table_columns` (terminal and Markdown alike)."""
    return [interval_text(row) or "–" if k == "success_interval" else format_cell(row.get(k), f)
            for k, _, f in table_columns()]


def markdown_table(rows: list[dict]) -> str:
    cols = table_columns()
    lines = ["| " + " | ".join(h for _, h, _ in cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(row_cells(r)) + " |")
    return "\n".join(lines)


def compare_markdown(results: Sequence[dict]) -> str:
    """One row per condition, one column per pilot: success (and the share held after it)."""
    conditions: list[str] = []
    for result in results:
        for row in result["rows"]:
            if row["condition"] not in conditions:
                conditions.append(row["condition"])
    header = "| condition | " + " | ".join(f"{r['pilot']} ({r['aircraft']})" for r in results) + " |"
    lines = [header, "|---|" + "---|" * len(results)]
    for name in conditions:
        cells = []
        for result in results:
            row = next((r for r in result["rows"] if r["condition"] == name), None)
            if row is None:
                cells.append("–")
                continue
            held = format_cell(row.get("hold_share"), "%")
            fails = ", ".join(f"{row[k]} {k.replace('_', ' ')}" for k in ("crash", "overtake", "near_miss", "timeout")
                              if row.get(k))
            interval = interval_text(row)
            cells.append(f"**{format_cell(row['success'], '%')}**" + (f" [{interval}]" if interval else "")
                         + f" (held {held}" + (f"; {fails})" if fails else ")"))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("| **overall** | " + " | ".join(
        f"**{format_cell(r['overall']['success'], '%')}** of {r['overall']['episodes']}"
        + (f" [{interval_text(r['overall'])}]" if interval_text(r["overall"]) else "") for r in results) + " |")
    return "\n".join(lines)
