"""Scenarios: where own-ship and target start, the start noise, and the target's manoeuvres.

A scenario is a TOML file (``sitl/scenarios/*.toml`` ship with modpilot; a user may
copy one and pass its path). Fields carry their unit in the name in the paper's units
(ft, ft/s, deg, km) and are converted to SI here, once. Unknown or missing fields and
wrong types are errors that name the file and the field.

Noise model (the paper's Table 4 "noise" column): every noisy field starts at
``nominal + U(lo, hi) * scale``, drawn afresh per flight from the world's seeded
generator; ``scale`` is the curriculum's success counter N (0 = the nominal start).
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ScenarioError
from .fdm import InitialConditions
from .state import FT_TO_M
from .target import Manoeuvre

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


@dataclass(frozen=True)
class TargetStart:
    range_m: float
    bearing_rad: float
    alt_offset_m: float
    heading_rad: float
    speed_mps: float
    manoeuvre: Manoeuvre
    after_handover: Manoeuvre | None = None


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file, in SI units."""

    name: str
    description: str
    own_ship: InitialConditions  # the nominal start
    noise: dict[str, tuple[float, float]] = field(default_factory=dict)  # noise field -> (lo, hi)
    target: TargetStart | None = None
    source: str = ""

    def sample_start(self, rng: np.random.Generator, scale: float) -> InitialConditions:
        """The own-ship's start for one flight: nominal + U(lo, hi) * ``scale`` per noisy field."""
        changes = {}
        for key in sorted(self.noise):  # a fixed order: the same seed gives the same draws
            lo, hi = self.noise[key]
            ic_field, to_si = _NOISE_FIELDS[key]
            draw = rng.uniform(lo, hi) * scale * to_si
            changes[ic_field] = changes.get(ic_field, getattr(self.own_ship, ic_field)) + draw
        return dataclasses.replace(self.own_ship, **changes)


def available_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (``approach``, ``track``, ``approach+track``) or a file."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            close = difflib.get_close_matches(str(name_or_path), available_scenarios(), n=2)
            hint = f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
            raise ScenarioError(
                f"unknown scenario {str(name_or_path)!r}.{hint} Expected one of "
                f"{available_scenarios()} or the path of a .toml file"
            )
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"cannot read scenario file {path}: {exc}") from exc
    return _parse(data, str(path))


class _Table:
    """Strict access to one TOML table: every key must be known, types checked."""

    def __init__(self, data: dict, where: str, source: str):
        self.data, self.where, self.source = data, where, source
        self.used: set[str] = set()

    def get(self, key: str, kind: type, default=...):
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise ScenarioError(f"{self.source}: missing field {self.where}{key}")
            return default
        value = self.data[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            raise ScenarioError(
                f"{self.source}: field {self.where}{key} = {value!r}: expected {kind.__name__}"
            )
        return value

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ScenarioError(
                f"{self.source}: unknown field(s) {', '.join(self.where + k for k in unknown)}; "
                f"expected among {sorted(self.used)}"
            )


def _manoeuvre(data: dict, where: str, source: str) -> Manoeuvre:
    t = _Table(data, where, source)
    m = Manoeuvre(
        kind=t.get("kind", str),
        start_s=t.get("start_s", float, 0.0),
        rate_deg_s=t.get("rate_deg_s", float, 0.0),
        turn_deg=t.get("turn_deg", float, 0.0),
        reverse_s=t.get("reverse_s", float, 30.0),
    )
    t.finish()
    return m


def _parse(data: dict, source: str) -> Scenario:
    top = _Table(data, "", source)
    own = _Table(top.get("own_ship", dict), "own_ship.", source)
    own_ic = InitialConditions(
        lat_deg=own.get("lat_deg", float),
        lon_deg=own.get("lon_deg", float),
        alt_m=own.get("alt_ft", float) * FT_TO_M,
        tas_mps=own.get("u_fps", float) * FT_TO_M,
        psi_rad=math.radians(own.get("heading_deg", float, 0.0)),
    )
    noise_table = _Table(own.get("noise", dict, {}), "own_ship.noise.", source)
    noise = {}
    for key in _NOISE_FIELDS:
        pair = noise_table.get(key, list, None)
        if pair is None:
            continue
        if len(pair) != 2 or not all(isinstance(v, (int, float)) for v in pair) or pair[0] > pair[1]:
            raise ScenarioError(
                f"{source}: field own_ship.noise.{key} = {pair!r}: expected [lo, hi] with lo <= hi"
            )
        noise[key] = (float(pair[0]), float(pair[1]))
    noise_table.finish()
    own.finish()
    try:
        own_ic.validate()
    except ValueError as exc:
        raise ScenarioError(f"{source}: own_ship: {exc}") from exc

    tgt = _Table(top.get("target", dict), "target.", source)
    after = tgt.get("after_handover", dict, None)
    target = TargetStart(
        range_m=tgt.get("range_km", float) * 1000.0,
        bearing_rad=math.radians(tgt.get("bearing_deg", float)),
        alt_offset_m=tgt.get("alt_offset_ft", float, 0.0) * FT_TO_M,
        heading_rad=math.radians(tgt.get("heading_deg", float)),
        speed_mps=tgt.get("speed_fps", float) * FT_TO_M,
        manoeuvre=_manoeuvre(tgt.get("manoeuvre", dict, {"kind": "straight"}), "target.manoeuvre.", source),
        after_handover=None if after is None else _manoeuvre(after, "target.after_handover.", source),
    )
    tgt.finish()
    scenario = Scenario(
        name=top.get("name", str),
        description=top.get("description", str, ""),
        own_ship=own_ic,
        noise=noise,
        target=target,
        source=source,
    )
    top.finish()
    return scenario
