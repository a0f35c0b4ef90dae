"""Geometry against hand-worked cases (paper Table 2, Figure 8)."""
import math
from types import SimpleNamespace

import pytest

from modpilot.companion.geometry import ned_offset_m, relative_geometry, wrap_pi
from modpilot.sitl.target import offset_lat_lon_deg

LAT0, LON0, ALT0 = 4.5, 3.5, 7620.0


def craft(north_m=0.0, east_m=0.0, up_m=0.0, heading_deg=0.0, speed_mps=100.0, climb_mps=0.0):
    lat, lon = offset_lat_lon_deg(LAT0, LON0, ALT0, north_m, east_m)
    psi = math.radians(heading_deg)
    return SimpleNamespace(lat_deg=lat, lon_deg=lon, alt_m=ALT0 + up_m, psi_rad=psi % (2 * math.pi),
                           vn_mps=speed_mps * math.cos(psi), ve_mps=speed_mps * math.sin(psi),
                           vd_mps=-climb_mps)


def deg(x):
    return math.degrees(x)


# On the curved Earth a target 8 km away "at the same altitude" sits 5 m below the UAV's
# horizon: AA and the bearing carry ~0.04 deg of curvature at these distances.
CURVATURE_DEG = 0.05


def test_directly_behind_same_heading():
    g = relative_geometry(craft(), craft(north_m=8000.0))
    assert g.distance_m == pytest.approx(8000.0, rel=1e-4)
    assert g.dx_m == pytest.approx(8000.0, rel=1e-4) and abs(g.dy_m) < 1e-3
    assert deg(g.heading_to_target_rad) == pytest.approx(0.0, abs=1e-6)
    assert deg(g.aspect_angle_rad) == pytest.approx(0.0, abs=CURVATURE_DEG)
    assert deg(g.heading_cross_angle_rad) == pytest.approx(0.0, abs=1e-9)


def test_head_on():
    g = relative_geometry(craft(), craft(north_m=8000.0, heading_deg=180.0))
    assert deg(g.aspect_angle_rad) == pytest.approx(180.0, abs=CURVATURE_DEG)
    assert deg(g.heading_cross_angle_rad) == pytest.approx(180.0, abs=1e-9)


def test_beam_target_crossing_left_to_right():
    # Target 5 km east, flying north: the UAV is off its left wing.
    g = relative_geometry(craft(), craft(east_m=5000.0, heading_deg=0.0))
    assert deg(g.heading_to_target_rad) == pytest.approx(90.0, abs=CURVATURE_DEG)
    assert deg(g.aspect_angle_rad) == pytest.approx(90.0, abs=CURVATURE_DEG)
    assert deg(g.heading_cross_angle_rad) == pytest.approx(0.0, abs=1e-9)


def test_above_and_below():
    above = relative_geometry(craft(), craft(north_m=4000.0, up_m=400.0))
    assert above.dz_m == pytest.approx(400.0, abs=2.0)  # up to Earth curvature (~1.3 m at 4 km)
    assert deg(above.pitch_to_target_rad) == pytest.approx(deg(math.atan2(400.0, 4000.0)), abs=0.05)
    below = relative_geometry(craft(), craft(north_m=4000.0, up_m=-400.0))
    assert below.dz_m < 0 and below.pitch_to_target_rad < 0


def test_heading_cross_angle_across_the_wrap():
    g = relative_geometry(craft(heading_deg=355.0), craft(north_m=3000.0, heading_deg=5.0))
    assert deg(g.heading_cross_angle_rad) == pytest.approx(10.0, abs=1e-9)
    g = relative_geometry(craft(heading_deg=179.0), craft(north_m=3000.0, heading_deg=-179.0))
    assert deg(g.heading_cross_angle_rad) == pytest.approx(2.0, abs=1e-9)


def test_heading_to_target_is_in_0_360_and_wrap_pi():
    g = relative_geometry(craft(), craft(north_m=1000.0, east_m=-1000.0))
    assert deg(g.heading_to_target_rad) == pytest.approx(315.0, abs=1e-3)
    assert wrap_pi(math.radians(350.0)) == pytest.approx(math.radians(-10.0))
    assert wrap_pi(math.pi) == pytest.approx(-math.pi)


@pytest.mark.parametrize("north, east, up", [(70_000.0, 12_000.0, 300.0), (-500.0, 20.0, -50.0)])
def test_ned_offset_matches_the_placed_point(north, east, up):
    lat, lon = offset_lat_lon_deg(LAT0, LON0, ALT0, north, east)
    n, e, d = ned_offset_m(LAT0, LON0, ALT0, lat, lon, ALT0 + up)
    # the local-tangent placement and the exact ECEF frame agree to 0.1 % at 70 km
    assert n == pytest.approx(north, rel=1e-3, abs=0.5)
    assert e == pytest.approx(east, rel=1e-3, abs=0.5)
    horizontal = math.hypot(north, east)
    curvature_drop_m = horizontal ** 2 / (2 * 6.37e6)
    assert -d == pytest.approx(up - curvature_drop_m, abs=1.0 + 0.01 * curvature_drop_m)
