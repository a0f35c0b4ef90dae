import math
from types import SimpleNamespace

import numpy as np
import pytest

from modpilot.companion.geometry import relative_geometry
from modpilot.companion.observation import (INDEX, OBSERVATION_SIZE, STATE_SIZE, ObservationStack, body_velocity,
                                   state_vector)
from modpilot.sitl import Controls, World


@pytest.mark.parametrize("phi, theta, psi", [(0.0, 0.0, 0.0), (0.3, -0.1, 2.0), (-0.8, 0.4, 5.5)])
def test_body_velocity_matches_jsbsim(phi, theta, psi):
    # JSBSim's own u, v, w (still air) against ours from its NED velocity and attitude.
    world = World("uav_type1", "track")
    world.reset(seed=0)
    s = world.step(Controls(aileron_norm=phi, elevator_norm=-theta, rudder_norm=0.2, throttle_norm=0.7))
    for _ in range(int(psi * 20)):
        s = world.step(Controls(aileron_norm=0.3, elevator_norm=-0.05, throttle_norm=0.7))
    o = s.own
    u, v, w = body_velocity(o.vn_mps, o.ve_mps, o.vd_mps, o.phi_rad, o.theta_rad, o.psi_rad)
    assert (u, v, w) == pytest.approx((o.u_mps, o.v_mps, o.w_mps), abs=1e-6)


def test_state_vector_layout_and_scaling():
    world = World("uav_type1", "track")
    s = world.reset(seed=0)
    ref = world.scenario.own_ship
    g = relative_geometry(s.own, s.target)
    x = state_vector(s.own, g, ref.lat_deg, ref.lon_deg)
    assert x.shape == (STATE_SIZE,)
    assert x[INDEX["x"]] == pytest.approx(0.0, abs=1e-9)
    assert x[INDEX["z"]] == pytest.approx(0.762, abs=1e-3)  # 7620 m / 10 km
    assert x[INDEX["u"]] == pytest.approx(152.4 / 200, abs=1e-3)
    assert x[INDEX["D"]] == pytest.approx(0.8, abs=1e-3)  # 8 km / 10 km
    assert x[INDEX["dx"]] == pytest.approx(0.8, abs=1e-3)
    assert x[INDEX["ht_minus_psi"]] == pytest.approx(0.0, abs=1e-6)


def test_heading_terms_are_continuous_across_north():
    def own(psi):
        return SimpleNamespace(lat_deg=4.5, lon_deg=3.5, alt_m=7620.0, vn_mps=150 * math.cos(psi),
                               ve_mps=150 * math.sin(psi), vd_mps=0.0, phi_rad=0.0, theta_rad=0.0,
                               psi_rad=psi % (2 * math.pi), p_rps=0.0, q_rps=0.0, r_rps=0.0)
    tgt = SimpleNamespace(lat_deg=4.6, lon_deg=3.5, alt_m=7620.0, vn_mps=90.0, ve_mps=0.0, vd_mps=0.0,
                          psi_rad=0.0)
    a = state_vector(own(-0.01), relative_geometry(own(-0.01), tgt), 4.5, 3.5)
    b = state_vector(own(0.01), relative_geometry(own(0.01), tgt), 4.5, 3.5)
    assert abs(a[INDEX["ht_minus_psi"]] - b[INDEX["ht_minus_psi"]]) < 0.01
    assert abs(a[INDEX["psi"]] - b[INDEX["psi"]]) < 0.01


def test_stack_keeps_the_last_five_oldest_first():
    stack = ObservationStack()
    v = stack.reset(np.full(STATE_SIZE, 1.0))
    assert v.shape == (OBSERVATION_SIZE,) and v.dtype == np.float32 and (v == 1.0).all()
    for k in range(2, 8):
        v = stack.push(np.full(STATE_SIZE, float(k)))
    assert list(v[::STATE_SIZE]) == [3.0, 4.0, 5.0, 6.0, 7.0]


def test_moving_the_reference_re_expresses_the_history():
    from modpilot.companion.observation import INDEX, SCALES, ObservationStack

    stack = ObservationStack()
    frame = np.zeros(20)
    frame[INDEX["x"]], frame[INDEX["y"]], frame[INDEX["D"]] = 60e3 / SCALES[0], -2e3 / SCALES[1], 0.8
    stack.reset(frame)
    moved = stack.move_reference(60e3, -2e3).reshape(5, 20)
    assert np.allclose(moved[:, INDEX["x"]], 0.0) and np.allclose(moved[:, INDEX["y"]], 0.0)
    assert np.allclose(moved[:, INDEX["D"]], 0.8)  # everything else as it was
