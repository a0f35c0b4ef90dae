"""The mission judge's target: the last seconds of distinct reports fitted (companion.judged_target)."""
import math

import numpy as np
import pytest

from modpilot.companion.geometry import ned_offset_m
from modpilot.companion.judged_target import EARTH_RADIUS_M, TargetFit, moved_to
from modpilot.companion.link import Track

LAT0, LON0, ALT0 = 47.0, 8.0, 7620.0
SPEED_MPS = 100.0  # north


def report(t_s: float, north_noise_m: float = 0.0, east_noise_m: float = 0.0) -> Track:
    """The companion's telemetry of a target flying north at SPEED_MPS, as one report."""
    north = SPEED_MPS * t_s + north_noise_m
    return Track(lat_deg=LAT0 + math.degrees(north / EARTH_RADIUS_M),
                 lon_deg=LON0 + math.degrees(east_noise_m / (EARTH_RADIUS_M * math.cos(math.radians(LAT0)))),
                 alt_m=ALT0, vn_mps=SPEED_MPS)


def error_m(target, t_s: float) -> float:
    north, east, _ = ned_offset_m(LAT0, LON0, ALT0, target.lat_deg, target.lon_deg, ALT0)
    return math.hypot(north - SPEED_MPS * t_s, east)


def test_a_fit_of_noisy_sparse_reports_scatters_less_than_the_reports():
    rng = np.random.default_rng(0)
    raw, fitted = [], []
    fit = TargetFit(window_s=8.0, step_s=0.2)
    held = None
    for k in range(600):  # 120 s at 0.2 s steps, a new report every 5 steps (1 Hz), held in between
        t = 0.2 * (k + 1)
        if k % 5 == 0:
            held = report(t, *rng.normal(0.0, 95.0, 2))  # ADS-B at ~3x its grade
        judged = fit.update(held)
        if k > 100:
            raw.append(error_m(held, t))  # the latest report against the truth now (it is up to 0.8 s old)
            fitted.append(error_m(judged, t))
    # 1-sigma 134 m of noise and up to 80 m of age against a line through ~8 reports: ~70 %
    assert np.sqrt(np.mean(np.square(fitted))) < 0.8 * np.sqrt(np.mean(np.square(raw)))


def test_a_held_report_counts_once_and_until_three_the_report_stands():
    fit = TargetFit(window_s=8.0, step_s=0.2)
    first = report(0.0, 50.0)
    for _ in range(20):  # one report, held for 4 s: still one report
        assert fit.update(first) is first
    second = report(1.0)
    assert fit.update(second) is second
    third = fit.update(report(2.0))
    assert isinstance(third, Track) and third.vn_mps == SPEED_MPS  # a fit: a copy, the reported velocity


@pytest.mark.parametrize("window_s", [0.0, -1.0, math.nan])
def test_a_window_that_is_not_positive_is_refused(window_s):
    with pytest.raises(ValueError, match="expected > 0"):
        TargetFit(window_s, 0.2)


def test_a_fitted_target_keeps_every_field_but_the_position_for_both_telemetry_types():
    from modpilot.sitl.state import AircraftState

    named = AircraftState(*range(len(AircraftState._fields)))
    moved = moved_to(named, 1.0, 2.0, 3.0)
    assert (moved.lat_deg, moved.lon_deg, moved.alt_m) == (1.0, 2.0, 3.0)
    assert moved._replace(lat_deg=named.lat_deg, lon_deg=named.lon_deg, alt_m=named.alt_m) == named
    track = report(0.0)
    assert moved_to(track, 1.0, 2.0, 3.0).vn_mps == track.vn_mps and track.alt_m == ALT0  # a copy, not in place
    with pytest.raises(TypeError, match="expected a NamedTuple or a dataclass"):
        moved_to(object(), 1.0, 2.0, 3.0)
