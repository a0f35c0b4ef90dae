"""The modpilot command as a user runs it (a real subprocess)."""
import pytest
import json
import subprocess
import sys


def run(*args):
    return subprocess.run([sys.executable, "-m", "modpilot", *args], capture_output=True, text=True,
                          timeout=120)


def test_help_lists_the_subcommands():
    r = run("--help")
    assert r.returncode == 0
    assert "aircraft" in r.stdout and "fly" in r.stdout


def test_fly_json_reports_the_flight(tmp_path):
    r = run("fly", "--aircraft", "uav_type2", "--scenario", "track", "--seconds", "40",
            "--every", "20", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert [s["t_s"] for s in data["samples"]] == [0.0, 20.0, 40.0]
    assert data["samples"][0]["D_km"] > data["samples"][-1]["D_km"]  # closing on the target
    assert abs(data["samples"][-1]["alt_ft"] - 25_000) < 300


def test_unknown_aircraft_exits_2_with_a_suggestion():
    r = run("fly", "--aircraft", "uav_typ2")
    assert r.returncode == 2
    assert "Did you mean 'uav_type2'" in r.stderr


def test_aircraft_json_lists_ours():
    r = run("aircraft", "--json")
    assert r.returncode == 0
    assert list(json.loads(r.stdout))[:2] == ["uav_type1", "uav_type2"]


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_a_bad_link_is_refused_with_the_field_and_its_range_before_anything_starts(tmp_path):
    r = run("sitl", "--instance", "97", "--link", '{"target_delay_s": 3.0}')
    assert r.returncode == 2 and "link.target_delay_s = 3.0: expected 0..2 s" in r.stderr, r.stderr
    bad = tmp_path / "link.toml"
    bad.write_text("[link]\nown_delay_s = -0.5\n")
    r = run("eval", "baseline/pursuit-track", "--episodes", "1", "--link", str(bad))
    assert r.returncode == 2 and "link.own_delay_s = -0.5: expected 0..1 s" in r.stderr, r.stderr
    r = run("eval", "baseline/pursuit-track", "--episodes", "1", "--link", "gentle", "degradd")
    assert r.returncode == 2 and "unknown link family 'degradd' (did you mean 'degraded'?)" in r.stderr, r.stderr
    for command in (("sitl", "--instance", "97"), ("demo", "--instance", "97")):  # the wire takes the same names
        r = run(*command, "--link", "degradd")
        assert r.returncode == 2 and "unknown link family 'degradd' (did you mean 'degraded'?)" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr
