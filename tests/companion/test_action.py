import pytest

from modpilot.companion.action import (StickCommand, action_to_stick, manual_control_to_stick, stick_to_action,
                              stick_to_manual_control)


@pytest.mark.parametrize("action, field, value", [
    ((1, 0, 0.5, 0), "aileron_norm", 1.0),     # s_x +1: stick right
    ((-1, 0, 0.5, 0), "aileron_norm", -1.0),
    ((0, 1, 0.5, 0), "elevator_norm", 1.0),    # s_y +1: stick forward (nose down)
    ((0, -1, 0.5, 0), "elevator_norm", -1.0),
    ((0, 0, 1.0, 0), "throttle_norm", 1.0),
    ((0, 0, 0.0, 0), "throttle_norm", 0.0),
    ((0, 0, 0.5, 1), "rudder_norm", 1.0),      # rho +1: right pedal
    ((0, 0, 0.5, -1), "rudder_norm", -1.0),
])
def test_every_sign_of_the_action_mapping(action, field, value):
    assert getattr(action_to_stick(action), field) == value


def test_out_of_range_actions_are_clipped():
    assert action_to_stick((3, -2, 1.5, -9)) == StickCommand(1.0, -1.0, -1.0, 1.0)
    assert action_to_stick((0, 0, -0.5, 0)).throttle_norm == 0.0


@pytest.mark.parametrize("stick, mc", [
    (StickCommand(0.5, 0, 0, 0), (0, 500, 0, 0)),        # y = roll, + right
    (StickCommand(0, 1.0, 0, 0), (1000, 0, 0, 0)),       # x = pitch, + stick forward
    (StickCommand(0, -1.0, 0, 0), (-1000, 0, 0, 0)),
    (StickCommand(0, 0, 0.25, 0), (0, 0, 0, 250)),       # r = yaw, + right
    (StickCommand(0, 0, 0, 0.7), (0, 0, 700, 0)),        # z = thrust 0..1000
])
def test_manual_control_fields_and_round_trip(stick, mc):
    assert stick_to_manual_control(stick) == mc
    assert manual_control_to_stick(*mc) == (stick, 0)


def test_manual_control_clamps_counts_and_holds_invalid_axes():
    last = StickCommand(0.1, 0.2, 0.3, 0.4)
    stick, clamped = manual_control_to_stick(5000, -1000, -20, 32767, last)
    assert clamped == 2  # x above 1000, z below 0
    assert stick == StickCommand(aileron_norm=-1.0, elevator_norm=1.0, rudder_norm=0.3, throttle_norm=0.0)
    held, _ = manual_control_to_stick(32767, 32767, 32767, 32767, last)
    assert held == last


def test_action_round_trip():
    a = (0.25, -0.5, 0.75, 0.1)
    assert list(stick_to_action(action_to_stick(a))) == pytest.approx(a)
