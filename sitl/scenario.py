"""Scenarios: distributions of flights -- where own-ship and target start, how the target
flies, the air, and the start noise.

A scenario is a TOML file (``sitl/scenarios/*.toml`` ship with modpilot; a user may copy
one and pass its path); docs/scenarios.md holds the whole schema. Fields carry their
unit in the name in the paper's units (ft, ft/s, deg, km, kt) and are converted to SI
here, once. Any numeric field may be a range ``[lo, hi]`` and a segment list a choice
among named lists, drawn per flight by :meth:`Scenario.draw` (``sitl.sampling``).
Unknown or missing fields, wrong types and ``lo > hi`` are errors naming the file and
the field; an unknown field gets a "did you mean", also when it is a misspelt required one
(``sped_fps``: the missing ``speed_fps`` and the unknown key beside it are named together).

Noise model (the paper's Table 4 "noise" column), on top of the drawn start: every noisy
field starts at ``drawn + U(lo, hi) * scale``; ``scale`` is the curriculum's success
counter N (0 = the drawn start itself).

``scenario_data`` (the raw TOML dict of a shipped scenario or a file) and
``parse_scenario`` are public so that a caller can deep-merge overrides into a base
scenario's dict and parse the result.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from modpilot.datafiles import named_toml, read_toml, toml_names

from .atmosphere import Atmosphere, AtmosphereSpec, parse_atmosphere
from .errors import ScenarioError
from .fdm import InitialConditions
from .sampling import Draws, Number, SegmentChoice, Table, bounds, centre, parse_segment_list
from .state import FT_TO_M
from .target import Envelope, Manoeuvre, Segment, line_of_sight_azimuth_rad, offset_lat_lon_deg

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

# noise field -> the InitialConditions field it perturbs and the scale to SI
_NOISE_FIELDS = {
    "lon_deg": ("lon_deg", 1.0),
    "lat_deg": ("lat_deg", 1.0),
    "alt_ft": ("alt_m", FT_TO_M),
    "theta_deg": ("dtheta_rad", math.pi / 180.0),
    "heading_deg": ("psi_rad", math.pi / 180.0),  # the heading the own-ship is trimmed at
    "u_fps": ("du_mps", FT_TO_M),
    "v_fps": ("dv_mps", FT_TO_M),
    "w_fps": ("dw_mps", FT_TO_M),
}
# [own_ship] fields in draw order: default (... = required); checked by InitialConditions
_OWN_SHIP_FIELDS = {"lat_deg": ..., "lon_deg": ..., "alt_ft": ..., "u_fps": ..., "heading_deg": 0.0}
# The keys of each table (what the parsers below read), for the did-you-mean of an error that an
# unknown key caused (a misspelt required field); docs/scenarios.md is the schema.
_TOP_KEYS = ("name", "description", "own_ship", "target", "atmosphere")
_OWN_SHIP_KEYS = (*_OWN_SHIP_FIELDS, "noise")
_TARGET_KEYS = ("range_km", "bearing_deg", "relative_bearing_deg", "alt_offset_ft", "heading_deg", "aspect_deg",
                "speed_fps", "floor_ft", "ceiling_ft", "acceleration_fps2", "manoeuvre", "segments", "after_handover",
                "after_handover_segments")
_MANOEUVRE_KEYS = ("kind", "start_s", "rate_deg_s", "turn_deg", "reverse_s")


@dataclass(frozen=True)
class TargetStart:
    """The target of one flight, placed, in SI units."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    heading_rad: float  # true
    speed_mps: float
    segments: tuple[Segment, ...]
    after_handover: tuple[Segment, ...] | None
    envelope: Envelope
    range_m: float
    bearing_rad: float  # true, from the own-ship's drawn start


@dataclass(frozen=True)
class ScenarioDraw:
    """One flight's draw of a scenario: the start before Table 4's noise, and what was drawn."""

    own_ship: InitialConditions
    target: TargetStart
    atmosphere: Atmosphere | None
    values: dict[str, float | int | str]  # field -> drawn value; segment lists -> option name


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file: numbers and ranges in the file's units, segment choices."""

    name: str
    description: str
    own_ship_spec: dict[str, Number]
    target_spec: dict[str, Number]
    segments: SegmentChoice
    after_handover: SegmentChoice | None = None
    atmosphere: AtmosphereSpec | None = None
    noise: dict[str, tuple[float, float]] = field(default_factory=dict)  # noise field -> (lo, hi)
    source: str = ""

    @property
    def own_ship(self) -> InitialConditions:
        """The nominal own-ship start: each range's midpoint (a fixed scenario's start)."""
        return _own_ic({k: centre(v) for k, v in self.own_ship_spec.items()})

    def draw(self, rng: np.random.Generator) -> ScenarioDraw:
        """Draw one flight: own-ship, target, segments, after-handover segments, atmosphere,
        in that order (each table in the schema's field order)."""
        d = Draws(rng)
        own = _own_ic({k: d.number(f"own_ship.{k}", v) for k, v in self.own_ship_spec.items()})
        target = {k: d.number(f"target.{k}", v) for k, v in self.target_spec.items()}
        segments = d.segments("target.segments", self.segments)
        after = None if self.after_handover is None else d.segments("target.after_handover_segments",
                                                                    self.after_handover)
        atmosphere = None if self.atmosphere is None else self.atmosphere.draw(d)
        try:
            own.validate()
        except ValueError as exc:
            raise ScenarioError(f"{self.source}: own_ship: {exc}") from exc
        return ScenarioDraw(own, _place_target(own, target, segments, after), atmosphere, d.values)

    def sample_start(self, rng: np.random.Generator, scale: float,
                     nominal: InitialConditions | None = None) -> InitialConditions:
        """The own-ship's start: ``nominal`` (default :attr:`own_ship`) + U(lo, hi) * ``scale``
        per noisy field."""
        nominal = nominal or self.own_ship
        changes = {}
        for key in sorted(self.noise):  # a fixed order: the same seed gives the same draws
            lo, hi = self.noise[key]
            ic_field, to_si = _NOISE_FIELDS[key]
            draw = rng.uniform(lo, hi) * scale * to_si
            changes[ic_field] = changes.get(ic_field, getattr(nominal, ic_field)) + draw
        return dataclasses.replace(nominal, **changes)


def _own_ic(own: dict[str, float]) -> InitialConditions:
    return InitialConditions(
        lat_deg=own["lat_deg"],
        lon_deg=own["lon_deg"],
        alt_m=own["alt_ft"] * FT_TO_M,
        tas_mps=own["u_fps"] * FT_TO_M,
        psi_rad=math.radians(own["heading_deg"]),
    )


def _place_target(own: InitialConditions, t: dict[str, float], segments: tuple[Segment, ...],
                  after: tuple[Segment, ...] | None) -> TargetStart:
    """Range and bearing from the own-ship's drawn start (true bearing, or relative to its
    heading); heading true, or from the aspect: heading = LOS azimuth at the target - aspect."""
    if "bearing_deg" in t:
        bearing = math.radians(t["bearing_deg"])
    else:
        bearing = own.psi_rad + math.radians(t["relative_bearing_deg"])
    range_m = t["range_km"] * 1000.0
    lat, lon = offset_lat_lon_deg(own.lat_deg, own.lon_deg, own.alt_m,
                                  range_m * math.cos(bearing), range_m * math.sin(bearing))
    alt_m = own.alt_m + t["alt_offset_ft"] * FT_TO_M
    envelope = Envelope(t["floor_ft"] * FT_TO_M, t["ceiling_ft"] * FT_TO_M, t["acceleration_fps2"] * FT_TO_M)
    alt_m = min(max(alt_m, envelope.floor_m), envelope.ceiling_m)  # starts inside its envelope
    if "heading_deg" in t:
        heading = math.radians(t["heading_deg"])
    else:  # aspect 0: the own-ship dead astern, the target flying away along the LOS
        los = line_of_sight_azimuth_rad(own.lat_deg, own.lon_deg, own.alt_m, lat, lon, alt_m)
        heading = (los - math.radians(t["aspect_deg"])) % (2 * math.pi)
    return TargetStart(lat, lon, alt_m, heading, t["speed_fps"] * FT_TO_M, segments, after,
                       envelope, range_m, bearing % (2 * math.pi))


# ------------------------------------------------------------------ files
def available_scenarios() -> list[str]:
    return toml_names(SCENARIO_DIR)


def scenario_path(name_or_path: str | Path) -> Path:
    """The file of a shipped scenario (by name: ``approach``, ``track-any``, ...) or a path."""
    return named_toml(name_or_path, SCENARIO_DIR, "scenario", ScenarioError, or_path="the path of a .toml file")


def scenario_data(name_or_path: str | Path) -> dict:
    """The raw TOML data of a shipped scenario or a file (to merge overrides into)."""
    return read_toml(scenario_path(name_or_path), "scenario", ScenarioError)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name or a scenario file."""
    return parse_scenario(scenario_data(name_or_path), str(scenario_path(name_or_path)))


# ------------------------------------------------------------------ parsing
def parse_scenario(data: dict, source: str) -> Scenario:
    """A scenario from its TOML data; ``source`` (a path, or a description of where the
    data came from) names it in errors."""
    top = Table(data, "", source)
    with _unknown_keys_named(top, _TOP_KEYS):
        own_data, target_data = top.get("own_ship", dict), top.get("target", dict)
    own_table = Table(own_data, "own_ship.", source)
    with _unknown_keys_named(own_table, _OWN_SHIP_KEYS):
        own = {k: own_table.number(k, default) for k, default in _OWN_SHIP_FIELDS.items()}
    noise = _noise(own_table.get("noise", dict, {}), source)
    own_table.finish()
    for corner in (0, 1):  # the envelope check on both ends of every range
        try:
            _own_ic({k: bounds(v)[corner] for k, v in own.items()}).validate()
        except ValueError as exc:
            raise ScenarioError(f"{source}: own_ship: {exc}") from exc
    tgt = Table(target_data, "target.", source)
    with _unknown_keys_named(tgt, _TARGET_KEYS):
        target = _target_fields(tgt)
    segments = _flight(tgt, "manoeuvre", "segments", source) or SegmentChoice.fixed((Segment(),))
    after = _flight(tgt, "after_handover", "after_handover_segments", source)
    tgt.finish()
    atmosphere = parse_atmosphere(top.get("atmosphere", dict), source) if top.has("atmosphere") else None
    with _unknown_keys_named(top, _TOP_KEYS):
        name = top.get("name", str)
    scenario = Scenario(
        name=name,
        description=top.get("description", str, ""),
        own_ship_spec=own,
        target_spec=target,
        segments=segments,
        after_handover=after,
        atmosphere=atmosphere,
        noise=noise,
        source=source,
    )
    top.finish()
    return scenario


def _target_fields(t: Table) -> dict[str, Number]:
    """[target]'s numbers in draw order; of each pair of placements exactly one."""
    out: dict[str, Number] = {"range_km": t.number("range_km", minimum=0.0)}
    for pair in (("bearing_deg", "relative_bearing_deg"), ("heading_deg", "aspect_deg")):
        key = t.one_of(*pair)
        if key is None:
            raise ScenarioError(f"{t.source}: missing field {t.where}{pair[0]} (or {t.where}{pair[1]})")
        out[key] = t.number(key)
        if pair[0] == "bearing_deg":
            out["alt_offset_ft"] = t.number("alt_offset_ft", 0.0)
    out["speed_fps"] = t.number("speed_fps", minimum=0.0, above=True)
    out["floor_ft"] = t.number("floor_ft", 3_000.0)
    out["ceiling_ft"] = t.number("ceiling_ft", 45_000.0)
    out["acceleration_fps2"] = t.number("acceleration_fps2", 5.0, minimum=0.0, above=True)
    if not bounds(out["floor_ft"])[1] < bounds(out["ceiling_ft"])[0]:
        raise ScenarioError(f"{t.source}: fields {t.where}floor_ft = {t.data.get('floor_ft', 3000.0)!r} and "
                            f"{t.where}ceiling_ft = {t.data.get('ceiling_ft', 45000.0)!r}: expected the floor "
                            "below the ceiling")
    return out


def _flight(t: Table, manoeuvre_key: str, segments_key: str, source: str) -> SegmentChoice | None:
    """A paper manoeuvre table (converted to segments) or a segment list, or neither."""
    key = t.one_of(manoeuvre_key, segments_key)
    if key is None:
        return None
    if key == segments_key:
        return parse_segment_list(t.data[key], f"{t.where}{key}", source)
    return SegmentChoice.fixed(_manoeuvre(t.get(key, dict), f"{t.where}{key}.", source).segments())


def _manoeuvre(data: dict, where: str, source: str) -> Manoeuvre:
    t = Table(data, where, source)
    with _unknown_keys_named(t, _MANOEUVRE_KEYS):
        fields = dict(kind=t.get("kind", str), start_s=t.get("start_s", float, 0.0),
                      rate_deg_s=t.get("rate_deg_s", float, 0.0), turn_deg=t.get("turn_deg", float, 0.0),
                      reverse_s=t.get("reverse_s", float, 30.0))
    t.finish()
    try:
        return Manoeuvre(**fields)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {where.rstrip('.')}: {exc}") from exc


def _noise(data: dict, source: str) -> dict[str, tuple[float, float]]:
    table = Table(data, "own_ship.noise.", source)
    noise = {}
    for key in _NOISE_FIELDS:
        pair = table.get(key, list, None)
        if pair is None:
            continue
        if len(pair) != 2 or not all(isinstance(v, (int, float)) for v in pair) or pair[0] > pair[1]:
            raise ScenarioError(
                f"{source}: field own_ship.noise.{key} = {pair!r}: expected [lo, hi] with lo <= hi"
            )
        noise[key] = (float(pair[0]), float(pair[1]))
    table.finish()
    return noise


@contextmanager
def _unknown_keys_named(table: Table, keys: tuple[str, ...]):
    """An error while reading ``table`` (a missing field, a wrong value) in a table that holds keys it does
    not know: the unknown keys are named beside the error, each with its "did you mean" -- ``sped_fps``
    is why ``speed_fps`` is missing. (Unknown keys of a table that reads well: ``Table.finish``.)"""
    try:
        yield
    except ScenarioError as exc:
        unknown = sorted(set(table.data) - set(keys))
        if not unknown:
            raise
        named = []
        for key in unknown:
            close = difflib.get_close_matches(key, keys, n=1)
            hint = (f" (did you mean {table.where}{close[0]}{'' if close[0] in table.data else ', which is missing'}?)"
                    if close else "")
            named.append(f"{table.where}{key}{hint}")
        raise ScenarioError(f"{exc}; unknown field{'s' if len(named) > 1 else ''} {', '.join(named)}: expected "
                            f"among {sorted(keys)}") from None
