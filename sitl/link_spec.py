"""Links drawn per flight: the ``[link]`` table and its draws (``sitl.link_model`` runs them).

The same table is a suite condition's ``[conditions.link]`` (``training.suite``), the file or
JSON of ``modpilot sitl --link`` and ``modpilot eval --link``, and ``LinkFamily(...)`` in
Python (``MissionEnv(sensor=...)``). Every field is a number or a range ``[lo, hi]`` drawn
uniformly per flight (``sitl.sampling``, as the scenario fields are), except ``dropout_s``,
whose range each gap draws its length from::

    [link]
    own_delay_s = [0.0, 1.0]         # own-ship telemetry late by
    target_delay_s = [0.0, 2.0]      # the target's reports late by
    target_report_hz = [1.0, 2.0]    # ADS-B: a new report this often, held in between (0: every sample)
    dropouts_per_min = [0.0, 2.0]    # gaps of the whole link, on average per minute ...
    target_dropouts_per_min = 0.0    # ... and of the target's reports alone
    dropout_s = [0.5, 3.0]           # each gap this long (drawn per gap)
    own_noise_grade = [0.0, 3.0]     # x the GNSS/INS grade (sitl.link_model.GRADE) ...
    target_noise_grade = [1.0, 4.0]  # ... and x the ADS-B grade

Each field's allowed values are ``sitl.link_model.LIMITS`` (both ends of a range); a negative
or non-finite value, ``lo > hi``, a value outside them or an unknown field is a
:class:`~sitl.errors.LinkError` that names the field and the allowed range (a "did you mean"
for unknown names). Draws happen in the order of the fields above; a fixed number draws
nothing. What was drawn is recorded as ``link.<field>`` (``World.drawn``'s form).
"""
from __future__ import annotations

import difflib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import LinkError
from .link_model import GRADE, LIMITS, LinkModel, LinkNoise
from .sampling import Draws, Number, Table, Uniform, bounds

_DRAWN = ("own_delay_s", "target_delay_s", "target_report_hz", "dropouts_per_min", "target_dropouts_per_min",
          "own_noise_grade", "target_noise_grade")


@dataclass(frozen=True)
class LinkFamily:
    """A link drawn per flight: each field a number or a ``sitl.sampling.Uniform`` range."""

    own_delay_s: Number = 0.0
    target_delay_s: Number = 0.0
    target_report_hz: Number = 0.0  # 0: a report with every sample; else 0.5..50 Hz at both ends
    dropouts_per_min: Number = 0.0
    target_dropouts_per_min: Number = 0.0
    dropout_s: tuple[float, float] = (0.5, 3.0)  # each gap's length (drawn per gap, not per flight)
    own_noise_grade: Number = 0.0
    target_noise_grade: Number = 0.0
    grade: LinkNoise = GRADE  # what a grade of 1 is

    def __post_init__(self) -> None:
        for name in _DRAWN:
            check_field(name, getattr(self, name))
        lo, hi = self.dropout_s
        check_field("dropout_s", Uniform(lo, hi) if lo != hi else lo)

    def draw(self, rng: np.random.Generator) -> LinkModel:
        return self.draw_recorded(rng)[0]

    def draw_recorded(self, rng: np.random.Generator) -> tuple[LinkModel, dict[str, float]]:
        """One flight's link, and what was drawn (``link.<field>`` -> value; fixed numbers draw nothing)."""
        d = Draws(rng)
        v = {name: d.number(f"link.{name}", getattr(self, name)) for name in _DRAWN}
        model = LinkModel(own_delay_s=v["own_delay_s"], target_delay_s=v["target_delay_s"],
                          target_report_hz=v["target_report_hz"], dropouts_per_min=v["dropouts_per_min"],
                          target_dropouts_per_min=v["target_dropouts_per_min"], dropout_s=tuple(self.dropout_s),
                          noise=self.grade.scaled(v["own_noise_grade"], v["target_noise_grade"]))
        return model, d.values

    def as_dict(self) -> dict:
        """The ``[link]`` table of this family (ranges as ``[lo, hi]``)."""
        def plain(value):
            return [value.lo, value.hi] if isinstance(value, Uniform) else value
        return {**{name: plain(getattr(self, name)) for name in _DRAWN}, "dropout_s": list(self.dropout_s)}


def check_field(name: str, value: Number, where: str = "link.", source: str = "link") -> None:
    """Both ends of ``value`` within ``LIMITS[name]`` (``target_report_hz``: or exactly 0), finite."""
    limit = LIMITS[name]
    lo, hi = bounds(value)
    ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (lo, hi))
    if ok and name == "target_report_hz" and lo == hi == 0:
        return
    if not ok or lo > hi or not (limit.lo <= lo and hi <= limit.hi):
        shown = [lo, hi] if isinstance(value, Uniform) else value
        raise LinkError(f"{source}: field {where}{name} = {shown!r}: expected {limit.text()}"
                        + (", a number or a range [lo, hi] with lo <= hi" if ok and lo > hi else ""))


def parse_link(data: object, source: str, where: str = "link.") -> LinkFamily:
    """A ``[link]`` table (its contents) as a :class:`LinkFamily`; ``where`` prefixes the field names in errors."""
    t = Table(data, where, source, LinkError)
    t.used.update((*_DRAWN, "dropout_s"))
    t.finish()  # an unknown field first, with its "did you mean"
    values = {name: _number(t, name, 0.0) for name in _DRAWN}
    dropout = _number(t, "dropout_s", Uniform(0.5, 3.0))
    return LinkFamily(**values, dropout_s=bounds(dropout))


def _number(t: Table, name: str, default: Number) -> Number:
    try:
        value = t.number(name, default)
    except LinkError as exc:  # not a number, or lo > hi: say what is allowed as well
        raise LinkError(f"{exc}; allowed: {LIMITS[name].text()}") from None
    check_field(name, value, t.where, t.source)
    return value


# the link families that ship, by name (``degraded``): training/links/<name>.toml
LINKS_DIR = Path(__file__).resolve().parents[1] / "training" / "links"


def shipped_link(spec: str | Path) -> str:
    """``spec`` itself, or the shipped family's file it names (``degraded`` -> ``LINKS_DIR/degraded.toml``); a
    bare name that no family has is refused with the closest one."""
    text = str(spec).strip()
    if text.startswith("{") or Path(text).expanduser().exists():
        return text
    shipped = LINKS_DIR / f"{text.removesuffix('.toml')}.toml"
    if shipped.is_file():
        return str(shipped)
    if not text.endswith(".toml") and "/" not in text:  # a name, not a path: which shipped family was meant
        names = sorted(p.stem for p in LINKS_DIR.glob("*.toml"))
        close = difflib.get_close_matches(text, names, n=1)
        raise LinkError(f"unknown link family {text!r}" + (f" (did you mean {close[0]!r}?)" if close else "")
                        + f": expected a shipped family ({', '.join(names)}), a TOML file with a [link] table "
                        "or its JSON")
    return text


def load_link(spec: str | Path) -> LinkFamily:
    """``spec``: a shipped family's name (``degraded``: ``LINKS_DIR``), a TOML file with a ``[link]`` table, or the
    table itself as a JSON object (``'{"own_delay_s": 0.4}'``)."""
    text = shipped_link(spec)
    if text.startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise LinkError(f"link JSON {text!r}: {exc}") from None
        return parse_link(data, "link JSON")
    path = Path(text).expanduser()
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise LinkError(f"cannot read link file {path}: {exc} (expected a TOML file with a [link] table, or a JSON "
                        "object of its fields)") from None
    top = Table(data, "", str(path), LinkError)
    top.has("link")
    top.get("description", str, "")
    top.finish()
    if "link" not in data:
        raise LinkError(f"{path}: missing table [link]")
    return parse_link(data["link"], str(path))
