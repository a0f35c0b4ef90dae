"""A curriculum over a scenario family's ranges: the air and the target's manoeuvres drawn from a
narrowed part of each range, widened to the whole family as the student's evaluation holds.

``narrowed(scenario, reach)`` is the family with its *difficulty ranges* cut to a fraction ``reach``
of their width, from their gentle end (the smallest magnitude):

- the steady wind's speed (``atmosphere.wind_speed_kt``), the turbulence's severity index
  (``atmosphere.turbulence.severity``, an integer) and the gusts' amplitudes
  (``atmosphere.gusts.horizontal_fps`` / ``vertical_fps``);
- every target segment's turn and climb rate (``target.segments``: the turns, the S-turn, the
  evasive weave, the sustained circles).

A range ``[lo, hi]`` with ``0 <= lo`` becomes ``[lo, lo + reach (hi - lo)]``; one with ``hi <= 0`` its
mirror, ``[hi - reach (hi - lo), hi]``; one across zero ``[reach lo, reach hi]``. What the family is
invariant to or does not grade by difficulty -- headings, bearings, wind direction, ranges, speeds,
altitudes, durations, the choice of manoeuvre -- is drawn as the family draws it; a uniform draw
takes the same random number whatever its range, so a seed flies the same start and manoeuvre at
every reach, in gentler air (the air is drawn last; past an integer draw its numbers may differ).
``reach = 1`` is the family itself.

``training.dagger`` flies its training flights (the teacher's and the student's) over the narrowed
family and evaluates over the whole one; the reach starts at ``range_curriculum`` and grows by it
each time an evaluation holds (Bengio et al. 2009's easy-to-hard order; the schedule is Jump-Start
RL's, ``training.dagger.JUMP_START_HOLDS``).
"""
from __future__ import annotations

import dataclasses

from modpilot.sitl import Scenario
from modpilot.sitl.sampling import Number, SegmentChoice, SegmentOption, SegmentSpec, Uniform

WIND_FIELDS = ("wind_speed_kt",)
TURBULENCE_FIELDS = ("severity",)
GUST_FIELDS = ("horizontal_fps", "vertical_fps")
SEGMENT_FIELDS = ("turn_rate_deg_s", "climb_rate_fps")


def narrowed_range(value: Number, reach: float) -> Number:
    """``value``'s range cut to ``reach`` of its width from its smallest magnitude (a number stays)."""
    if not isinstance(value, Uniform) or reach >= 1.0:
        return value
    lo, hi = value.lo, value.hi
    if lo >= 0.0:
        lo, hi = lo, lo + reach * (hi - lo)
    elif hi <= 0.0:
        lo, hi = hi - reach * (hi - lo), hi
    else:
        lo, hi = reach * lo, reach * hi
    if value.integer:  # a whole index (the turbulence's severity): the cut rounded, its gentle end kept
        lo, hi = round(lo), round(hi)
    return Uniform(lo, hi, value.integer)


def narrowed(scenario: Scenario, reach: float) -> Scenario:
    """The family with its difficulty ranges at ``reach`` (0 < reach <= 1) of their width."""
    if not 0.0 < reach <= 1.0:
        raise ValueError(f"reach {reach!r}: expected a fraction 0 < reach <= 1 of the family's ranges")
    if reach == 1.0:
        return scenario
    changes: dict = {"segments": _choice(scenario.segments, reach)}
    if scenario.after_handover is not None:
        changes["after_handover"] = _choice(scenario.after_handover, reach)
    if scenario.atmosphere is not None:
        a = scenario.atmosphere
        changes["atmosphere"] = dataclasses.replace(
            a, wind=_table(a.wind, WIND_FIELDS, reach), turbulence=_table(a.turbulence, TURBULENCE_FIELDS, reach),
            gusts=_table(a.gusts, GUST_FIELDS, reach))
    return dataclasses.replace(scenario, **changes)


def _table(table: dict[str, Number] | None, fields: tuple[str, ...], reach: float) -> dict[str, Number] | None:
    if table is None:
        return None
    return {k: narrowed_range(v, reach) if k in fields else v for k, v in table.items()}


def _choice(choice: SegmentChoice, reach: float) -> SegmentChoice:
    def segment(s):
        if not isinstance(s, SegmentSpec):
            return s  # a fixed segment (no range in it)
        return dataclasses.replace(s, **{f: narrowed_range(getattr(s, f), reach) for f in SEGMENT_FIELDS})

    return dataclasses.replace(choice, options=tuple(
        SegmentOption(o.name, o.weight, tuple(segment(s) for s in o.segments)) for o in choice.options))
