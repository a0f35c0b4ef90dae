"""Custom modes, phases and terminations come from the dialect, and every mission end has its code."""
import pytest

from modpilot.companion import missions
from modpilot.mavlink_defs import modpilot as dialect
from modpilot.mavlink_defs.modes import CustomMode, Phase, Termination, enum_label, termination_code


@pytest.mark.parametrize("enum, prefix", [(CustomMode, "MODPILOT_CUSTOM_MODE_"), (Phase, "MODPILOT_PHASE_"),
                                          (Termination, "MODPILOT_TERMINATION_")])
def test_each_member_is_the_dialect_s_number(enum, prefix):
    assert len(enum) > 1
    for member in enum:
        assert member == getattr(dialect, prefix + member.name)


def test_every_mission_end_has_a_termination_code():
    reasons = (missions.SUCCESS, missions.CRASH, missions.OVERTAKE, missions.TIMEOUT, missions.NEAR_MISS)
    assert {termination_code(r) for r in reasons} | {termination_code(None)} == set(Termination)
    with pytest.raises(ValueError, match="expected None or one of"):
        termination_code("landed")


def test_labels_are_what_the_status_shows():
    assert Phase.LINK_LOST.label == "link_lost" == enum_label(dialect, "MODPILOT_PHASE", Phase.LINK_LOST)
    assert enum_label(dialect, "MODPILOT_PHASE", 99) == "99"


# ---------------------------------------------------------------- flight modes
def test_the_flight_mode_names_are_the_contracts_and_the_dialects():
    from modpilot.companion.contract import FLIGHT_MODES as CONTRACT_MODES
    from modpilot.mavlink_defs.flight_modes import DEFAULT_FLIGHT_MODE, FLIGHT_MODE_NAMES
    from modpilot.mavlink_defs.modes import FLIGHT_MODES

    assert FLIGHT_MODE_NAMES == CONTRACT_MODES == tuple(FLIGHT_MODES) == ("manual", "stabilised")
    assert all(mode.label == name for name, mode in FLIGHT_MODES.items()) and DEFAULT_FLIGHT_MODE == "manual"


def test_ground_stations_name_our_modes_by_arduplanes_table():
    # MAVProxy (pymavlink's mode_string_v10) names a fixed wing's custom_mode by ArduPlane's numbers
    from pymavlink import mavutil

    shown = {mode: mavutil.mode_mapping_apm[mode] for mode in CustomMode}
    assert shown == {CustomMode.MANUAL: "MANUAL", CustomMode.STABILISED: "FBWA", CustomMode.FAILSAFE: "STABILIZE",
                     CustomMode.AUTO: "AUTO"}


def test_a_mode_request_round_trips_and_anything_else_asks_for_none():
    from modpilot.mavlink_defs.flight_modes import UnknownFlightMode
    from modpilot.mavlink_defs.modes import requested_mode, set_mode_params

    for name in ("manual", "stabilised", "auto"):
        base_mode, custom_mode = set_mode_params(name)
        assert base_mode & dialect.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert requested_mode(float(base_mode), float(custom_mode)) == name  # DO_SET_MODE params are floats
    flag = float(dialect.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    for base_mode, custom_mode in [(flag, CustomMode.FAILSAFE), (flag, 7.0), (flag, 5.5),
                                   (flag, -1.0), (flag, float("nan")), (0.0, CustomMode.STABILISED),
                                   (float(dialect.MAV_MODE_STABILIZE_ARMED), 0.0)]:
        assert requested_mode(base_mode, custom_mode) is None, (base_mode, custom_mode)
    with pytest.raises(UnknownFlightMode, match="Did you mean 'manual'"):
        set_mode_params("manuel")
