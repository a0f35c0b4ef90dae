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
