"""A misspelt key in a scenario is named, with its "did you mean", also when the field it misspells is a
required one (the error then is the missing field, and the unknown key beside it is why)."""
import copy
import subprocess
import sys

import pytest

from modpilot.sitl import ScenarioError
from modpilot.sitl.scenario import (_MANOEUVRE_KEYS, _OWN_SHIP_KEYS, _TARGET_KEYS, _TOP_KEYS, available_scenarios,
                                    parse_scenario, scenario_data, scenario_path)
from tests.mavtools import fresh_instance

BASE = scenario_data("approach+track")


def _renamed(path: tuple[str, ...], new: str) -> dict:
    data = copy.deepcopy(BASE)
    table = data
    for key in path[:-1]:
        table = table[key]
    table[new] = table.pop(path[-1])
    return data


@pytest.mark.parametrize("path, typo, message", [
    (("target", "speed_fps"), "sped_fps", "missing field target.speed_fps; unknown field target.sped_fps (did you "
     "mean target.speed_fps, which is missing?)"),
    (("own_ship", "alt_ft"), "alt_fts", "missing field own_ship.alt_ft; unknown field own_ship.alt_fts (did you "
     "mean own_ship.alt_ft, which is missing?)"),
    (("target", "bearing_deg"), "bearing_dg", "missing field target.bearing_deg (or target.relative_bearing_deg); "
     "unknown field target.bearing_dg (did you mean target.bearing_deg, which is missing?)"),
    (("target",), "targt", "missing field target; unknown field targt (did you mean target, which is missing?)"),
    (("name",), "nme", "missing field name; unknown field nme (did you mean name, which is missing?)"),
    (("target", "manoeuvre", "kind"), "knd", "missing field target.manoeuvre.kind; unknown field "
     "target.manoeuvre.knd (did you mean target.manoeuvre.kind, which is missing?)"),
])
def test_a_misspelt_required_key_is_named_with_a_did_you_mean(path, typo, message):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_renamed(path, typo), "my.toml")
    assert str(err.value).startswith(f"my.toml: {message}: expected among "), str(err.value)


def test_a_misspelt_optional_key_is_still_refused_by_name():
    data = copy.deepcopy(BASE)
    data["target"]["flor_ft"] = 3000.0
    with pytest.raises(ScenarioError, match=r"unknown field\(s\) target\.flor_ft.*Did you mean target\.'floor_ft'"):
        parse_scenario(data, "my.toml")


def test_an_unknown_key_that_resembles_nothing_is_named_without_a_guess():
    data = _renamed(("target", "speed_fps"), "zzz")
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, "my.toml")
    assert "unknown field target.zzz: expected among" in str(err.value) and "did you mean" not in str(err.value)


def test_the_key_tables_hold_every_key_the_shipped_scenarios_use():
    """The did-you-mean's lists are the schema the parser reads: no shipped scenario has a key beyond them."""
    for name in available_scenarios():
        data = scenario_data(name)
        parse_scenario(data, name)
        assert set(data) <= set(_TOP_KEYS), name
        assert set(data["own_ship"]) <= set(_OWN_SHIP_KEYS), name
        assert set(data["target"]) <= set(_TARGET_KEYS), name
        for key in ("manoeuvre", "after_handover"):
            assert set(data["target"].get(key, {})) <= set(_MANOEUVRE_KEYS), name


def test_modpilot_sitl_says_it_in_one_line(tmp_path):
    scenario = tmp_path / "misspelt.toml"
    scenario.write_text(scenario_path("track").read_text().replace("speed_fps =", "sped_fps ="))
    out = subprocess.run([sys.executable, "-m", "modpilot", "sitl", "--scenario", str(scenario), "--max-sim-s", "0.1",
                          "--instance", str(fresh_instance())], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == [
        f"error: {scenario}: missing field target.speed_fps; unknown field target.sped_fps (did you mean "
        f"target.speed_fps, which is missing?): expected among {sorted(_TARGET_KEYS)}"], out.stderr
