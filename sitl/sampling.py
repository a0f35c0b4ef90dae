"""Scenario values drawn per flight: uniform ranges, choices among segment lists, and the
strict reading of TOML tables that knows them.

A numeric field is a number or a range ``[lo, hi]`` (``lo <= hi``), drawn uniformly per
flight from the world's seeded generator; an integer field draws an integer in
``lo..hi`` inclusive. A segment list is a list of segment tables, or a choice among named
lists (``{ choice = [{ name, weight, segments = [...] }, ...] }``). Draws happen in a fixed
order (the schema's, not the file's), and a fixed number draws nothing: a scenario
without ranges leaves the generator untouched, so the paper's scenarios and their start
noise draw exactly what they drew before ranges existed. Every draw is recorded by
field (``Draws.values``) so that evaluation reports can group episodes by what was drawn.
"""
from __future__ import annotations

import bisect
import difflib
import math
from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError
from .target import Segment


@dataclass(frozen=True, slots=True)
class Uniform:
    """A range drawn uniformly per flight (integers: each of ``lo..hi`` equally likely)."""

    lo: float
    hi: float
    integer: bool = False

    def draw(self, rng: np.random.Generator) -> float | int:
        if self.integer:
            return int(rng.integers(int(self.lo), int(self.hi) + 1))
        return float(rng.uniform(self.lo, self.hi))

    @property
    def centre(self) -> float:
        return 0.5 * (self.lo + self.hi)


Number = float | int | Uniform


def centre(value: Number) -> float:
    """A range's midpoint, or the number itself (the distribution's nominal value)."""
    return value.centre if isinstance(value, Uniform) else value


def bounds(value: Number) -> tuple[float, float]:
    return (value.lo, value.hi) if isinstance(value, Uniform) else (value, value)


@dataclass(frozen=True, slots=True)
class SegmentSpec:
    """A segment with ranges in it; ``speed_fps=None`` keeps the target's speed."""

    duration_s: Number = math.inf
    turn_rate_deg_s: Number = 0.0
    climb_rate_fps: Number = 0.0
    speed_fps: Number | None = None


@dataclass(frozen=True, slots=True)
class SegmentOption:
    name: str
    weight: float
    segments: tuple[Segment | SegmentSpec, ...]  # fixed segments are Segments already


@dataclass(frozen=True, slots=True)
class SegmentChoice:
    """A segment list (one option, ``named=False``) or a choice among named lists."""

    options: tuple[SegmentOption, ...]
    named: bool = False

    @classmethod
    def fixed(cls, segments: tuple[Segment, ...]) -> SegmentChoice:
        return cls((SegmentOption("", 1.0, segments),))


class Draws:
    """One flight's draws from the world's generator, recorded as field -> value."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.values: dict[str, float | int | str] = {}

    def number(self, where: str, value: Number) -> float | int:
        if not isinstance(value, Uniform):
            return value
        drawn = value.draw(self.rng)
        self.values[where] = drawn
        return drawn

    def segments(self, where: str, choice: SegmentChoice) -> tuple[Segment, ...]:
        """Pick an option (by weight), then draw its segments' ranges, in list order."""
        option = choice.options[0]
        if len(choice.options) > 1:
            cumulative = np.cumsum([o.weight for o in choice.options])
            u = self.rng.random() * cumulative[-1]
            option = choice.options[min(bisect.bisect_right(cumulative.tolist(), u), len(cumulative) - 1)]
        if choice.named:
            self.values[where] = option.name
        return tuple(s if isinstance(s, Segment) else self._segment(f"{where}[{i}]", s)
                     for i, s in enumerate(option.segments))

    def _segment(self, where: str, spec: SegmentSpec) -> Segment:
        speed = None if spec.speed_fps is None else self.number(f"{where}.speed_fps", spec.speed_fps)
        return Segment(
            duration_s=self.number(f"{where}.duration_s", spec.duration_s),
            turn_rate_deg_s=self.number(f"{where}.turn_rate_deg_s", spec.turn_rate_deg_s),
            climb_rate_fps=self.number(f"{where}.climb_rate_fps", spec.climb_rate_fps),
            speed_fps=speed,
        )


class Table:
    """Strict access to one TOML table: every key must be known, types checked.

    Errors name the file (``source``) and the field (``where`` + key) and say what was
    expected; an unknown key gets a "did you mean". ``error_class``: the ScenarioError raised
    (e.g. ``LinkError`` for a link specification).
    """

    def __init__(self, data: object, where: str, source: str, error_class: type[ScenarioError] = ScenarioError):
        if not isinstance(data, dict):
            raise error_class(f"{source}: {where.rstrip('.') or 'the file'} = {data!r}: expected a table")
        self.data, self.where, self.source, self.error_class = data, where, source, error_class
        self.used: set[str] = set()

    def error(self, key: str, value: object, expected: str) -> ScenarioError:
        return self.error_class(f"{self.source}: field {self.where}{key} = {value!r}: expected {expected}")

    def has(self, key: str) -> bool:
        self.used.add(key)
        return key in self.data

    def get(self, key: str, kind: type, default=...):
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error_class(f"{self.source}: missing field {self.where}{key}")
            return default
        value = self.data[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            raise self.error(key, value, kind.__name__)
        return value

    def number(self, key: str, default=..., *, minimum: float = -math.inf, above: bool = False,
               integer: bool = False) -> Number:
        """A number or a range ``[lo, hi]``; ``minimum`` (``above``: strictly) bounds both ends."""
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error_class(f"{self.source}: missing field {self.where}{key}")
            return default
        value = self.data[key]
        kind = "an integer" if integer else "a number"
        expected = f"{kind} or a range [lo, hi] of them"
        if isinstance(value, list):
            if len(value) != 2 or not all(_is_number(v, integer) for v in value):
                raise self.error(key, value, expected)
            lo, hi = (int(v) if integer else float(v) for v in value)
            if lo > hi:
                raise self.error(key, value, "a range [lo, hi] with lo <= hi")
            parsed: Number = Uniform(lo, hi, integer)
        elif _is_number(value, integer):
            lo = hi = parsed = int(value) if integer else float(value)
        else:
            raise self.error(key, value, expected)
        if lo < minimum or above and lo <= minimum:
            raise self.error(key, value, f"values {'>' if above else '>='} {minimum:g}")
        return parsed

    def one_of(self, *keys: str) -> str | None:
        """The one of ``keys`` the table gives (``None``: neither); both is an error."""
        given = [k for k in keys if self.has(k)]
        if len(given) > 1:
            raise self.error_class(f"{self.source}: fields {' and '.join(self.where + k for k in given)}: "
                                f"expected exactly one of them")
        return given[0] if given else None

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            hints = [difflib.get_close_matches(k, sorted(self.used), n=1) for k in unknown]
            hint = "".join(f" Did you mean {self.where}{h[0]!r}?" for h in hints if h)
            raise self.error_class(
                f"{self.source}: unknown field(s) {', '.join(self.where + k for k in unknown)}; "
                f"expected among {sorted(self.used)}.{hint}"
            )


def _is_number(value: object, integer: bool = False) -> bool:
    if isinstance(value, bool):
        return False
    return isinstance(value, int) if integer else isinstance(value, (int, float))


# ------------------------------------------------------------------ segment lists
def parse_segment_list(value: object, where: str, source: str) -> SegmentChoice:
    """``[[...segments]]`` tables, or ``{ choice = [{ name, weight?, segments }, ...] }``."""
    if isinstance(value, list):
        return SegmentChoice((SegmentOption("", 1.0, _segments(value, where, source)),))
    table = Table(value, f"{where}.", source)
    table.has("choice")
    table.finish()  # an unknown key first: it says more than "missing choice"
    options_data = table.get("choice", list)
    if not options_data:
        raise ScenarioError(f"{source}: field {where}.choice: expected at least one option")
    options, names = [], set()
    for i, data in enumerate(options_data):
        t = Table(data, f"{where}.choice[{i}].", source)
        name = t.get("name", str)
        if name in names:
            raise t.error("name", name, "a name not used by another option")
        names.add(name)
        weight = t.get("weight", float, 1.0)
        if not weight > 0:
            raise t.error("weight", weight, "a weight > 0")
        options.append(SegmentOption(name, weight, _segments(t.get("segments", list), f"{where}.{name}", source)))
        t.finish()
    return SegmentChoice(tuple(options), named=True)


REPEAT_MAX = 1000  # { repeat = N, segments = [...] }: N at most this


def _segments(items: list, where: str, source: str, open_end: bool = True) -> tuple[Segment | SegmentSpec, ...]:
    """A segment list's tables; ``{ repeat = N, segments = [...] }`` stands for N copies of its list
    in a row, each copy drawing its own ranges (an evasive target's weave for the whole flight)."""
    if not items:
        raise ScenarioError(f"{source}: field {where}: expected at least one segment")
    out = []
    for i, data in enumerate(items):
        if isinstance(data, dict) and "repeat" in data:
            out.extend(_repeat(data, f"{where}[{i}]", source))
            continue
        t = Table(data, f"{where}[{i}].", source)
        last = open_end and i == len(items) - 1  # the last segment lasts to the end of the flight
        duration = t.number("duration_s", math.inf if last else ..., minimum=0.0, above=True)
        spec = SegmentSpec(
            duration_s=duration,
            turn_rate_deg_s=t.number("turn_rate_deg_s", 0.0),
            climb_rate_fps=t.number("climb_rate_fps", 0.0),
            speed_fps=t.number("speed_fps", None, minimum=0.0, above=True),
        )
        t.finish()
        fixed = not any(isinstance(getattr(spec, f), Uniform) for f in spec.__dataclass_fields__)
        out.append(Segment(spec.duration_s, spec.turn_rate_deg_s, spec.climb_rate_fps, spec.speed_fps)
                   if fixed else spec)
    return tuple(out)


def _repeat(data: dict, where: str, source: str) -> tuple[Segment | SegmentSpec, ...]:
    """``{ repeat = N, segments = [...] }``: every repeated segment needs its ``duration_s``."""
    t = Table(data, f"{where}.", source)
    t.used.update(("repeat", "segments"))
    t.finish()  # an unknown key first: it says more than "missing segments"
    count = t.get("repeat", int)
    if not 1 <= count <= REPEAT_MAX:
        raise t.error("repeat", count, f"a count 1..{REPEAT_MAX}")
    inner = t.get("segments", list)
    return _segments(inner, f"{where}.segments", source, open_end=False) * count
