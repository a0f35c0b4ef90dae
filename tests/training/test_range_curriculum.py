"""A curriculum over a family's ranges: the difficulty ranges narrowed from their gentle end, the rest as drawn."""
import math

import numpy as np
import pytest

from modpilot.sitl import load_scenario
from modpilot.sitl.sampling import SegmentSpec, Uniform
from modpilot.training.range_curriculum import narrowed, narrowed_range

ROUGH = load_scenario("track-any-rough")


def _spec(scenario, option: str) -> list[SegmentSpec]:
    return [s for o in scenario.segments.options if o.name == option for s in o.segments
            if isinstance(s, SegmentSpec)]


def test_a_range_is_cut_from_its_smallest_magnitude():
    assert narrowed_range(Uniform(0.0, 80.0), 0.25) == Uniform(0.0, 20.0)
    assert narrowed_range(Uniform(0.5, 3.0), 0.5) == Uniform(0.5, 1.75)
    assert narrowed_range(Uniform(-3.0, -0.5), 0.5) == Uniform(-1.75, -0.5)  # the mirror: toward zero
    assert narrowed_range(Uniform(-20.0, 20.0), 0.5) == Uniform(-10.0, 10.0)  # across zero: both sides
    assert narrowed_range(Uniform(0, 6, integer=True), 0.5) == Uniform(0, 3, integer=True)
    assert narrowed_range(Uniform(0, 6, integer=True), 0.1) == Uniform(0, 1, integer=True)  # whole, from 0
    assert narrowed_range(12.0, 0.5) == 12.0 and narrowed_range(Uniform(1.0, 2.0), 1.0) == Uniform(1.0, 2.0)


def test_the_family_at_half_reach_narrows_the_air_and_the_manoeuvres_alone():
    half = narrowed(ROUGH, 0.5)
    a, h = ROUGH.atmosphere, half.atmosphere
    assert h.wind["wind_speed_kt"] == Uniform(0.0, 40.0) and h.wind["wind_from_deg"] == a.wind["wind_from_deg"]
    assert h.turbulence["severity"] == Uniform(0, 3, integer=True)
    assert h.gusts["horizontal_fps"] == Uniform(0.0, 20.0) and h.gusts["vertical_fps"] == Uniform(-10.0, 10.0)
    assert h.gusts["from_deg"] == a.gusts["from_deg"] and h.gusts["first_s"] == a.gusts["first_s"]
    assert _spec(half, "right")[1].turn_rate_deg_s == Uniform(0.5, 1.75)
    assert _spec(half, "evasive")[1].turn_rate_deg_s == Uniform(1.0, 2.5)
    assert _spec(half, "climb")[1].climb_rate_fps == Uniform(5.0, 12.5)
    assert _spec(half, "right")[0].duration_s == _spec(ROUGH, "right")[0].duration_s  # durations as drawn
    assert half.target_spec == ROUGH.target_spec and half.own_ship_spec == ROUGH.own_ship_spec
    assert narrowed(ROUGH, 1.0) is ROUGH


def test_a_seed_flies_the_same_geometry_at_every_reach_in_gentler_air():
    for seed in range(20):
        full, gentle = (s.draw(np.random.default_rng(seed)) for s in (ROUGH, narrowed(ROUGH, 0.25)))
        assert full.values["target.segments"] == gentle.values["target.segments"]  # the same manoeuvre
        for key in ("own_ship.heading_deg", "target.range_km", "target.aspect_deg", "atmosphere.wind_from_deg"):
            assert full.values[key] == gentle.values[key]
        assert gentle.values["atmosphere.wind_speed_kt"] == pytest.approx(0.25 * full.values["atmosphere.wind_speed_kt"])
        assert gentle.values["atmosphere.turbulence.severity"] <= 2


@pytest.mark.parametrize("reach", [0.0, -0.5, 1.5, math.nan])
def test_a_reach_outside_the_family_is_refused(reach):
    with pytest.raises(ValueError, match="expected a fraction 0 < reach <= 1"):
        narrowed(ROUGH, reach)
