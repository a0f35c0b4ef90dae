"""The air the own-ship flies in: steady wind, turbulence and gusts, through JSBSim's models.

A scenario's optional ``[atmosphere]`` table (docs/scenarios.md) is drawn per flight into
an :class:`Atmosphere` (SI units); :class:`~sitl.fdm.FlightDynamics` applies it:

* **Trim in still air, then enter the air mass.** JSBSim's trim is fragile in a
  crosswind, and a uniform steady wind does not change the aerodynamic equilibrium, only
  the ground track. So the aircraft is trimmed in still air; then its ground velocity
  becomes the trimmed air-relative velocity plus the wind (:func:`enter_air_mass`), and
  it starts in trimmed flight relative to the moving air, drifting with it. No jolt.
* **Turbulence** is JSBSim's own (``atmosphere/turb-type`` 3 = MIL-F-8785C / Dryden as
  in MIL-STD-1797A, 4 = the same with Tustin discretisation), its intensity the
  ``atmosphere/turbulence/milspec/severity`` index (probability of exceedance: 3 light,
  4 moderate, 6 severe; above 2,000 ft the intensity depends on it and the altitude
  only, below on ``windspeed_at_20ft_AGL-fps`` too). It is switched on after trim and
  driven by the winds model's own generator, seeded per flight from the scenario's draw
  (``atmosphere/randomseed``): the same episode seed gives the same turbulence.
* **Gusts** are scheduled here, not with JSBSim's ``cosine-gust`` (whose transformed
  direction survives a reset mid-gust): a 1 - cos rise, a hold and a 1 - cos fade, every
  ``interval_s`` from ``first_s``, written each frame to ``atmosphere/gust-*-fps``.

Every flight starts from still air (:func:`still_air`): nothing carries over.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ScenarioError
from .sampling import Draws, Number, Table
from .state import FT_TO_M, M_TO_FT

KT_TO_MPS = 1852.0 / 3600.0
TURBULENCE_TYPES = {3: "Milspec (Dryden)", 4: "Tustin (Dryden)"}  # JSBSim's tType values


@dataclass(frozen=True, slots=True)
class Turbulence:
    type: int  # JSBSim atmosphere/turb-type
    severity: int  # atmosphere/turbulence/milspec/severity: 0 (off) .. 7
    windspeed_at_20ft_mps: float  # matters below 2,000 ft only
    seed: int  # atmosphere/randomseed


@dataclass(frozen=True, slots=True)
class Gusts:
    """1 - cos gusts: peak velocity (NED, m/s) reached after ``rise_s``, held, faded out."""

    first_s: float
    interval_s: float  # between gust starts; 0 = one gust
    rise_s: float
    hold_s: float
    fade_s: float
    north_mps: float
    east_mps: float
    down_mps: float

    def factor(self, t_s: float) -> float:
        """The share of the peak gust at sim time ``t_s`` (0 between gusts)."""
        if t_s < self.first_s:
            return 0.0
        e = t_s - self.first_s
        if self.interval_s > 0:
            e %= self.interval_s
        if e < self.rise_s:
            return 0.5 * (1.0 - math.cos(math.pi * e / self.rise_s))
        e -= self.rise_s
        if e <= self.hold_s:
            return 1.0
        e -= self.hold_s
        return 0.5 * (1.0 + math.cos(math.pi * e / self.fade_s)) if e < self.fade_s else 0.0


@dataclass(frozen=True, slots=True)
class Atmosphere:
    """One flight's air: steady wind (NED, m/s, the air's velocity), turbulence, gusts."""

    wind_north_mps: float = 0.0
    wind_east_mps: float = 0.0
    turbulence: Turbulence | None = None
    gusts: Gusts | None = None

    @property
    def still(self) -> bool:
        return not (self.wind_north_mps or self.wind_east_mps or self.gusts
                    or self.turbulence and self.turbulence.severity)


def air_velocity_mps(speed_mps: float, from_rad: float) -> tuple[float, float]:
    """North and east velocity of air that comes *from* ``from_rad`` (the meteorologists' way)."""
    return -speed_mps * math.cos(from_rad), -speed_mps * math.sin(from_rad)


# ------------------------------------------------------------------ the scenario table
@dataclass(frozen=True)
class AtmosphereSpec:
    """The ``[atmosphere]`` table as parsed: numbers or ranges, drawn per flight."""

    source: str
    wind: dict[str, Number]
    turbulence: dict[str, Number] | None
    gusts: dict[str, Number] | None

    def draw(self, draws: Draws) -> Atmosphere:
        w = {k: draws.number(f"atmosphere.{k}", v) for k, v in self.wind.items()}
        north, east = air_velocity_mps(w["wind_speed_kt"] * KT_TO_MPS, math.radians(w["wind_from_deg"]))
        turbulence = gusts = None
        if self.turbulence is not None:
            t = {k: draws.number(f"atmosphere.turbulence.{k}", v) for k, v in self.turbulence.items()}
            seed = int(draws.rng.integers(1, 2**31 - 1))
            draws.values["atmosphere.turbulence.seed"] = seed
            turbulence = Turbulence(t["type"], t["severity"], t["windspeed_at_20ft_fps"] * FT_TO_M, seed)
        if self.gusts is not None:
            g = {k: draws.number(f"atmosphere.gusts.{k}", v) for k, v in self.gusts.items()}
            gusts = self._gusts(g)
        return Atmosphere(north, east, turbulence, gusts)

    def _gusts(self, g: dict[str, float]) -> Gusts:
        length = g["rise_s"] + g["hold_s"] + g["fade_s"]
        if g["interval_s"] and g["interval_s"] < length:
            raise ScenarioError(
                f"{self.source}: atmosphere.gusts.interval_s = {g['interval_s']:g} s: expected 0 (one gust) "
                f"or at least rise_s + hold_s + fade_s = {length:g} s, so that gusts do not overlap"
            )
        north, east = air_velocity_mps(g["horizontal_fps"] * FT_TO_M, math.radians(g["from_deg"]))
        return Gusts(g["first_s"], g["interval_s"], g["rise_s"], g["hold_s"], g["fade_s"],
                     north, east, -g["vertical_fps"] * FT_TO_M)


def parse_atmosphere(data: object, source: str) -> AtmosphereSpec:
    table = Table(data, "atmosphere.", source)
    wind = {
        "wind_speed_kt": table.number("wind_speed_kt", 0.0, minimum=0.0),
        "wind_from_deg": table.number("wind_from_deg", 0.0),
    }
    turbulence = gusts = None
    if table.has("turbulence"):
        t = Table(table.get("turbulence", dict), "atmosphere.turbulence.", source)
        turbulence = {
            "type": t.number("type", 3, minimum=3, integer=True),
            "severity": t.number("severity", integer=True, minimum=0),
            "windspeed_at_20ft_fps": t.number("windspeed_at_20ft_fps", 0.0, minimum=0.0),
        }
        for key, top in (("type", max(TURBULENCE_TYPES)), ("severity", 7)):
            value = t.data[key] if key in t.data else turbulence[key]
            if max(value if isinstance(value, list) else [value]) > top:
                expected = f"one of {TURBULENCE_TYPES}" if key == "type" else "an index 0..7"
                raise t.error(key, value, expected)
        t.finish()
    if table.has("gusts"):
        g = Table(table.get("gusts", dict), "atmosphere.gusts.", source)
        gusts = {
            "first_s": g.number("first_s", 0.0, minimum=0.0),
            "interval_s": g.number("interval_s", 0.0, minimum=0.0),
            "rise_s": g.number("rise_s", 2.0, minimum=0.0, above=True),
            "hold_s": g.number("hold_s", 0.0, minimum=0.0),
            "fade_s": g.number("fade_s", 2.0, minimum=0.0, above=True),
            "horizontal_fps": g.number("horizontal_fps", 0.0, minimum=0.0),
            "from_deg": g.number("from_deg", 0.0),
            "vertical_fps": g.number("vertical_fps", 0.0),
        }
        g.finish()
    table.finish()
    return AtmosphereSpec(source, wind, turbulence, gusts)


# ------------------------------------------------------------------ JSBSim's side
_GUST_PROPERTIES = ("atmosphere/gust-north-fps", "atmosphere/gust-east-fps", "atmosphere/gust-down-fps")


def still_air(x) -> None:
    """Zero JSBSim's steady wind, gusts and turbulence intensity (the FGFDMExec ``x``).

    JSBSim also derives a wind of ~1e-13 ft/s from the IC's rounding; zeroing it here
    keeps it from carrying over into the next flight.
    """
    for axis in ("north", "east", "down"):
        x[f"atmosphere/wind-{axis}-fps"] = 0.0
    for prop in _GUST_PROPERTIES:
        x[prop] = 0.0
    x["atmosphere/turbulence/milspec/severity"] = 0


def enter_air_mass(x, atmosphere: Atmosphere) -> None:
    """Move the trimmed still-air state into the steady wind: same attitude, same
    air-relative velocity, ground velocity = air velocity + wind."""
    wind_n = atmosphere.wind_north_mps * M_TO_FT
    wind_e = atmosphere.wind_east_mps * M_TO_FT
    air = [x[f"velocities/v-{axis}-fps"] for axis in ("north", "east", "down")]
    x["ic/theta-rad"] = x["attitude/theta-rad"]
    x["ic/phi-rad"] = x["attitude/phi-rad"]
    x["ic/psi-true-rad"] = x["attitude/psi-rad"]
    # JSBSim's IC wind direction is where the wind blows *to* (checked by flying). The
    # ground velocity is written after the wind: the IC keeps its wind, so the air-relative
    # velocity is the trimmed one again (alpha, beta and airspeed as trimmed).
    x["ic/vw-mag-fps"] = math.hypot(wind_n, wind_e)
    x["ic/vw-dir-deg"] = math.degrees(math.atan2(wind_e, wind_n))
    x["ic/vn-fps"], x["ic/ve-fps"], x["ic/vd-fps"] = air[0] + wind_n, air[1] + wind_e, air[2]
    x.run_ic()
    x["atmosphere/wind-north-fps"] = wind_n  # exactly, not the IC's rounding of it
    x["atmosphere/wind-east-fps"] = wind_e
    x["atmosphere/wind-down-fps"] = 0.0


def start_turbulence(x, turbulence: Turbulence) -> None:
    x["atmosphere/randomseed"] = turbulence.seed  # a fresh generator for the winds model
    x["atmosphere/turb-type"] = turbulence.type
    x["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = turbulence.windspeed_at_20ft_mps * M_TO_FT
    x["atmosphere/turbulence/milspec/severity"] = turbulence.severity


def gust_nodes(manager) -> list:
    return [manager.get_node(p, False) for p in _GUST_PROPERTIES]
