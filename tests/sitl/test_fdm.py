import math
import os

import pytest

from modpilot.sitl import (AircraftLoadError, Controls, FlightDynamics, InitialConditionError,
                  InitialConditions, NonFiniteStateError, UnknownAircraftError, available_aircraft)
from modpilot.sitl.flight_test import cruise_start
from modpilot.sitl.state import FT_TO_M


def test_catalogue_has_ours_first_and_the_packages_models():
    names = list(available_aircraft())
    assert names[:2] == ["uav_type1", "uav_type2"]
    assert {"f16", "global5000"} <= set(names)


def test_unknown_aircraft_suggests_the_closest_names():
    with pytest.raises(UnknownAircraftError) as err:
        FlightDynamics("uav_typ1")
    assert "Did you mean 'uav_type1'" in str(err.value)
    assert "global5000" in str(err.value)  # and lists what is available


def test_broken_aircraft_file_names_the_file_and_the_reason(tmp_path):
    folder = tmp_path / "broken"
    folder.mkdir()
    xml = folder / "broken.xml"
    xml.write_text("<?xml version='1.0'?>\n<fdm_config name='broken'><metrics></fdm_config>")
    with pytest.raises(AircraftLoadError) as err:
        FlightDynamics(str(xml))
    assert str(xml) in str(err.value)
    assert len(str(err.value)) > len(str(xml)) + 40  # JSBSim's reason is quoted


@pytest.mark.parametrize("field, value", [
    ("alt_m", -10.0), ("alt_m", math.nan), ("tas_mps", 0.0), ("lat_deg", 95.0), ("psi_rad", math.inf),
])
def test_initial_conditions_outside_the_envelope_name_the_field(field, value):
    fields = dict(lat_deg=4.5, lon_deg=3.5, alt_m=7620.0, tas_mps=152.4)
    fields[field] = value
    with pytest.raises(InitialConditionError, match=field):
        InitialConditions(**fields).validate()


def test_state_is_si_and_trimmed_at_the_start_condition():
    fdm = FlightDynamics("uav_type1")
    s = fdm.reset(cruise_start())
    assert s.alt_m == pytest.approx(25_000 * FT_TO_M, abs=0.01)
    assert s.tas_mps == pytest.approx(500 * FT_TO_M, rel=1e-6)
    assert 0.0 < fdm.trim.throttle_norm < 1.0
    assert 0.0 <= s.psi_rad < 2 * math.pi


def test_reset_reuses_the_loaded_model_and_restarts_the_clock():
    fdm = FlightDynamics("uav_type2")
    exec_before = fdm._exec
    fdm.reset(cruise_start())
    fdm.step(Controls(throttle_norm=1.0), 600)
    assert fdm.state().time_s == pytest.approx(5.0)
    s = fdm.reset(cruise_start())
    assert fdm._exec is exec_before
    assert s.time_s == 0.0
    assert fdm["propulsion/tank[0]/contents-lbs"] == pytest.approx(2500.0)  # refuelled


def test_non_finite_state_is_reported_not_passed_on():
    fdm = FlightDynamics("uav_type1")
    fdm.reset(cruise_start())
    fdm["position/h-sl-ft"] = math.nan
    with pytest.raises(NonFiniteStateError, match="non-finite state"):
        fdm.state()


def test_non_finite_controls_are_rejected():
    fdm = FlightDynamics("uav_type1")
    fdm.reset(cruise_start())
    with pytest.raises(ValueError, match="elevator_norm"):
        fdm.step(Controls(elevator_norm=math.nan), 1)


@pytest.mark.parametrize("name", ["f16", "global5000"])
def test_shipped_aircraft_load_by_name_quietly_and_write_no_files(name, tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    fdm = FlightDynamics(name)
    fdm.reset(cruise_start())
    s = fdm.step(Controls(throttle_norm=fdm.trim.throttle_norm), 120 * 10)
    assert abs(s.alt_m - 25_000 * FT_TO_M) < 100.0
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # no banner, no complaints about outputs
    assert os.listdir(tmp_path) == []  # global5000 would write a CSV file here
