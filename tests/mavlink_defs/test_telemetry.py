"""Telemetry both sides read: what the SITL encodes decodes to the same SI values, to the unit."""
import math

import pytest

from modpilot.mavlink_defs import modpilot as dialect
from modpilot.mavlink_defs.framing import DatagramParser, pack
from modpilot.mavlink_defs.telemetry import (decode_attitude, decode_global_position_int, decode_home_position,
                                             encode_attitude, encode_global_position_int, encode_home_position)
from modpilot.sitl.state import AircraftState

STATE = AircraftState(time_s=64.6, lat_deg=4.512345678, lon_deg=-3.5000001, alt_m=7620.1234, vn_mps=150.123,
                      ve_mps=-20.456, vd_mps=-1.234, u_mps=151.0, v_mps=0.0, w_mps=0.0, phi_rad=0.3,
                      theta_rad=-0.05, psi_rad=3.5, p_rps=0.01, q_rps=-0.02, r_rps=0.03, tas_mps=151.0)


def _wire(msg):
    """Through the bytes, as a receiver sees it."""
    (decoded,), bad = DatagramParser(dialect).parse(pack(msg, dialect.MAVLink(None)))
    return decoded


def test_global_position_int_round_trips_to_its_units():
    p = decode_global_position_int(_wire(encode_global_position_int(dialect, STATE.time_s, STATE, home_alt_m=7000.0)))
    assert p.time_boot_ms == 64600  # rounded, not floored
    assert p.lat_deg == pytest.approx(STATE.lat_deg, abs=0.5e-7)
    assert p.lon_deg == pytest.approx(STATE.lon_deg, abs=0.5e-7)
    assert p.alt_m == pytest.approx(STATE.alt_m, abs=0.5e-3) and p.relative_alt_m == pytest.approx(620.1234, abs=0.5e-3)
    for got, sent in zip((p.vn_mps, p.ve_mps, p.vd_mps), (STATE.vn_mps, STATE.ve_mps, STATE.vd_mps)):
        assert got == pytest.approx(sent, abs=0.005)
    assert p.heading_deg == pytest.approx(math.degrees(3.5), abs=0.005)


def test_an_unknown_heading_decodes_to_nan():
    msg = dialect.MAVLink_global_position_int_message(0, 0, 0, 0, 0, 0, 0, 0, 65535)
    assert math.isnan(decode_global_position_int(msg).heading_deg)


def test_attitude_sends_yaw_in_minus_pi_pi_and_decodes_a_heading_in_0_2pi():
    msg = _wire(encode_attitude(dialect, STATE.time_s, STATE))
    assert -math.pi <= msg.yaw < math.pi
    a = decode_attitude(msg)
    assert a.psi_rad == pytest.approx(STATE.psi_rad, abs=1e-6) and a.phi_rad == pytest.approx(0.3, abs=1e-7)
    assert (a.p_rps, a.q_rps, a.r_rps) == pytest.approx((0.01, -0.02, 0.03), abs=1e-7)
    assert a.heading_deg == pytest.approx(math.degrees(3.5), abs=1e-4) and a.time_boot_ms == 64600


def test_home_position_round_trips():
    h = decode_home_position(_wire(encode_home_position(dialect, 1.0, STATE)))
    assert tuple(h) == pytest.approx((STATE.lat_deg, STATE.lon_deg, STATE.alt_m), abs=1e-3)
