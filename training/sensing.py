"""What the pilot observes: telemetry late, sparse, interrupted and noisy, as a real link gives it.

The training env and the evaluation build the pilot's observation from the world's
*true* state, while missions are judged on it. The link between the two is modelled once,
in ``sitl.link_model`` (the SITL's companion stream runs the same code): own-ship telemetry
and the target's reports delayed apart, the target reported at its own rate and held in
between, dropouts, GNSS/INS and ADS-B noise; ``sitl.link_spec.LinkFamily`` draws one per
flight from ranges (the ``[link]`` table). Judging stays on the true state: a pilot fooled
by its sensors fails for real.

This module keeps the first, simpler form: a :class:`SensorModel` (``delay_steps`` agent
steps of 0.2 s for both aircraft, white noise per field; a suite's ``[conditions.sensor]``),
:class:`SensorFamily` (``--sensor-mix``) and :class:`Sensor`. They run on the same link and
give the flights they gave before it existed, bit for bit (tests/training/test_sensing.py).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from modpilot.sitl.link_model import GRADE, LIMITS, LINK_SEED_SALT, Link, LinkModel, LinkNoise
from modpilot.sitl.link_spec import LINKS_DIR, LinkFamily, load_link, parse_link
from modpilot.sitl.state import AircraftState

__all__ = ["GRADE", "LINK_GRADE", "LINK_SEED_SALT", "Link", "LinkFamily", "LinkMix", "LinkModel", "LinkNoise",
           "LINKS_DIR", "Sensor", "SensorFamily", "SensorModel", "flight_link", "load_link", "load_links", "parse_link"]


MAX_DELAY_STEPS = round(LIMITS["own_delay_s"].hi / 0.2)  # 5 agent steps: a module's stack


@dataclass(frozen=True)
class SensorModel:
    """Noise (1 sigma, white, per agent step) and delay of the pilot's telemetry. All zero: perfect."""

    delay_steps: int = 0  # the pilot sees the state of this many agent steps ago
    position_noise_m: float = 0.0  # own-ship horizontal position (GNSS)
    altitude_noise_m: float = 0.0  # own-ship altitude
    velocity_noise_mps: float = 0.0  # own-ship NED velocity, each axis
    attitude_noise_deg: float = 0.0  # own-ship roll, pitch, heading
    rate_noise_deg_s: float = 0.0  # own-ship body rates
    target_position_noise_m: float = 0.0  # the target's reported position, horizontal and vertical
    target_velocity_noise_mps: float = 0.0  # the target's reported NED velocity

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 0 or not math.isfinite(value):
                raise ValueError(f"sensor {f.name}={value!r}: expected a finite number >= 0")
        if int(self.delay_steps) != self.delay_steps:
            raise ValueError(f"sensor delay_steps={self.delay_steps!r}: expected a whole number of agent steps")
        if self.delay_steps > MAX_DELAY_STEPS:
            raise ValueError(f"sensor delay_steps={self.delay_steps!r}: expected 0..{MAX_DELAY_STEPS} agent steps of "
                             f"0.2 s ({LIMITS['own_delay_s'].text()})")

    @property
    def perfect(self) -> bool:
        return all(getattr(self, f.name) == 0 for f in fields(self))

    def link_model(self, step_s: float = 0.2) -> LinkModel:
        """The same link in ``sitl.link_model``'s terms: both aircraft ``delay_steps`` agent steps late."""
        delay_s = self.delay_steps * step_s
        return LinkModel(own_delay_s=delay_s, target_delay_s=delay_s,
                         noise=LinkNoise(**{f.name: getattr(self, f.name) for f in fields(LinkNoise)}))

    @classmethod
    def from_dict(cls, data: dict, where: str = "sensor") -> "SensorModel":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {unknown}; expected among {sorted(known)}")
        return cls(**data)


# GNSS / INS own-ship and ADS-B target grade, 1 sigma per 0.2 s step (the generalist suite's
# "noisy telemetry" condition flies exactly this)
LINK_GRADE = SensorModel(**asdict(GRADE))


@dataclass(frozen=True)
class SensorFamily:
    """Telemetry drawn per training episode (``modpilot train --sensor-mix``): perfect, late, noisy.

    Each episode draws its delay from ``delay_steps`` (uniformly) and, with probability
    ``noise_share``, noise of ``grade`` scaled by a factor drawn from U(0, ``noise_scale_max``):
    a family around the link a real vehicle has, not one setting, so that a pilot trained on
    it is judged on conditions it never saw exactly.
    """

    delay_steps: tuple[int, ...] = (0, 0, 1, 2, 3)
    noise_share: float = 0.5
    noise_scale_max: float = 1.5
    grade: SensorModel = LINK_GRADE

    def draw(self, rng: np.random.Generator) -> SensorModel:
        delay = int(self.delay_steps[int(rng.integers(len(self.delay_steps)))])
        k = float(rng.uniform(0.0, self.noise_scale_max)) if rng.random() < self.noise_share else 0.0
        scaled = {f.name: getattr(self.grade, f.name) * k for f in fields(SensorModel) if f.name != "delay_steps"}
        return SensorModel(delay_steps=delay, **scaled)


class Sensor:
    """The link from the true states to what the pilot sees, for one flight of agent steps (``step_s`` apart)."""

    def __init__(self, model: SensorModel | LinkModel, rng: np.random.Generator, step_s: float = 0.2):
        self.model, self.rng, self.step_s = model, rng, step_s
        self.link = Link(model.link_model(step_s) if isinstance(model, SensorModel) else model, rng)
        self._steps = 0

    def reset(self, own: AircraftState, target: AircraftState) -> tuple[AircraftState, AircraftState]:
        """A new flight: the history is the start (the pilot cannot see before it)."""
        self._steps = 0
        return self.link.reset(0.0, own, target)

    def observe(self, own: AircraftState, target: AircraftState) -> tuple[AircraftState, AircraftState]:
        self._steps += 1
        return self.link.observe(self._steps * self.step_s, own, target)


@dataclass(frozen=True)
class LinkMix:
    """Links drawn per training flight from several families, one family per flight with equal odds
    (``modpilot train --algo dagger --link A.toml B.toml``): e.g. the generalist's gentle link and a
    degraded one, which one ``[link]`` table of uniform ranges cannot say together."""

    families: tuple[LinkFamily, ...]

    def __post_init__(self) -> None:
        if not self.families:
            raise ValueError("LinkMix: expected at least one LinkFamily")

    def draw_recorded(self, rng: np.random.Generator) -> tuple[LinkModel, dict[str, float]]:
        index = int(rng.integers(len(self.families)))
        model, drawn = self.families[index].draw_recorded(rng)
        return model, {"link.family": index, **drawn}


def load_links(specs: str | list[str] | tuple[str, ...]) -> LinkFamily | LinkMix:
    """One link family as itself, several as a :class:`LinkMix` of them in the order given; each a shipped
    family by name (``degraded``: ``LINKS_DIR``), a TOML file with a ``[link]`` table, or its JSON."""
    if isinstance(specs, str):
        specs = [specs]
    families = tuple(load_link(spec) for spec in specs)
    return families[0] if len(families) == 1 else LinkMix(families)


Given = SensorModel | SensorFamily | LinkModel | LinkFamily | LinkMix


def flight_link(given: Given | None, world_seed: int, step_s: float) -> tuple[SensorModel | LinkModel, Link, dict]:
    """One flight's link from what an env was given: a family drawn from the flight's seed, a model as given.
    Returns the model flown, its running :class:`Link` and what was drawn (``link.<field>``: LinkFamily only)."""
    rng = np.random.default_rng(world_seed ^ LINK_SEED_SALT)
    given = given if given is not None else SensorModel()
    drawn: dict = {}
    if isinstance(given, (LinkFamily, LinkMix)):
        used, drawn = given.draw_recorded(rng)
    elif isinstance(given, SensorFamily):
        used = given.draw(rng)
    elif isinstance(given, (SensorModel, LinkModel)):
        used = given
    else:
        raise TypeError(f"sensor={given!r}: expected a SensorModel, SensorFamily, LinkModel, LinkFamily or LinkMix")
    model = used.link_model(step_s) if isinstance(used, SensorModel) else used
    return used, Link(model, rng), drawn
