"""The suite on a tiny battery: its table, its determinism, its files, its errors."""
import json

import pytest

from modpilot.cli import main
from modpilot.training.suite import SuiteError, load_suite
from modpilot.training.suite_runner import PilotSet, run_suite

TINY = """
name = "tiny"
episodes = 2
after_success_s = 10.0

[[conditions]]
name = "straight, near"
missions = ["track-hold"]
scenario = "track-any"
[conditions.overrides.target]
range_km = [4.0, 5.0]
segments = [{ turn_rate_deg_s = 0.0 }]

[[conditions]]
name = "left turn, near, 1 step late"
missions = ["track-hold"]
scenario = "track-any"
[conditions.overrides.target]
range_km = [4.0, 5.0]
segments = [{ turn_rate_deg_s = [-2.0, -1.0] }]
[conditions.sensor]
delay_steps = 1

[[conditions]]
name = "approach from behind"
missions = ["approach-hold"]
scenario = "approach-any"
episodes = 1
unset = ["target.heading_deg"]
[conditions.overrides.target]
range_km = 30.0
aspect_deg = 0.0
"""


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.mark.slow
def test_the_pursuit_baseline_flies_the_tiny_suite_and_hands_off_does_not(tiny):
    suite = load_suite(tiny)
    pursuit = run_suite(suite, PilotSet(baseline="pursuit"), seed=5)
    rows = {r["condition"]: r for r in pursuit["rows"]}
    assert list(rows) == ["straight, near", "left turn, near, 1 step late", "approach from behind"]
    straight = rows["straight, near"]
    assert straight["episodes"] == 2 and straight["success"] == 1.0
    assert straight["hold_share"] > 0.9 and straight["closest_after_success_m"] > 500.0
    assert 30.0 < straight["time_to_success_s"] < 600.0  # at least the 30 s hold
    assert straight["fuel_used_kg"] > 0 and straight["stick_rate_per_s"] > 0
    assert pursuit["overall"]["episodes"] == 5
    hands_off = run_suite(suite, PilotSet(baseline="hands-off"), seed=5)
    left = {r["condition"]: r for r in hands_off["rows"]}["left turn, near, 1 step late"]
    assert left["success"] == 0.0 and left["crash"] + left["overtake"] + left["near_miss"] + left["timeout"] == 2
    # one episode's result depends on its seed only: the same in a second run
    again = run_suite(load_suite(tiny), PilotSet(baseline="pursuit"), seed=5)
    assert again["episodes"] == pursuit["episodes"]


def test_a_module_flies_only_the_conditions_of_its_kind(tiny, tmp_path):
    from tests.tiny import tiny_module

    module = tiny_module(tmp_path / "m", "track", env_steps=300)
    suite = load_suite(tiny)
    result = run_suite(suite, PilotSet(modules=(str(module),)), seed=5)
    assert [r["condition"] for r in result["rows"]] == ["straight, near", "left turn, near, 1 step late"]
    assert result["skipped"] == ["approach from behind"]
    for row in result["rows"]:
        assert row["episodes"] == 2 and 0.0 <= row["success"] <= 1.0
        assert sum(row[k] for k in ("crash", "overtake", "near_miss", "timeout")) == round(2 * (1 - row["success"]))


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_only_flies_a_condition_on_the_seeds_it_has_in_the_whole_suite(tiny):
    suite = load_suite(tiny)
    pilots = PilotSet(baseline="hands-off", aircraft="uav_type1")
    whole = run_suite(suite, pilots, seed=5)
    alone = run_suite(suite, pilots, seed=5, only=["left turn, near, 1 step late"])  # the second condition
    assert [r["condition"] for r in alone["rows"]] == ["left turn, near, 1 step late"] and alone["skipped"] == []
    assert alone["episodes"]["left turn, near, 1 step late"] == whole["episodes"]["left turn, near, 1 step late"]


@pytest.mark.slow
def test_the_command_writes_json_markdown_and_a_picture(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["suite", "--baseline", "pursuit", "--suite", str(tiny), "--only", "straight, near",
                 "--seed", "3", "--workers", "1", "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["rows"][0]["condition"] == "straight, near" and "episodes" not in printed
    saved = json.loads((out / "suite.json").read_text())
    assert len(saved["episodes"]["straight, near"]) == 2
    assert (out / "suite.png").stat().st_size > 10_000
    assert "| straight, near | 2 |" in (out / "suite.md").read_text()


def test_shipped_suites_load_and_cover_the_corners():
    generalist = load_suite("generalist")
    names = " ".join(c.name for c in generalist.conditions)
    assert len(generalist.conditions) >= 12
    for corner in ("left", "right", "straight", "S-turn", "climb", "descent", "head-on", "abeam", "near", "far",
                   "high", "low", "wind", "turbulence", "noisy", "late", "faster", "other UAV"):
        assert corner in names, corner
    assert {c.aircraft for c in generalist.conditions} == {None, "other"}
    assert [c.name for c in load_suite("paper").conditions][0] == "paper approach"
    assert load_suite("paper", episodes=3).conditions[0].episodes == 3


@pytest.mark.parametrize("change, message", [
    (("scenario = \"track-any\"", "scenario = \"track-anyy\"", 1), "track-anyy"),
    (("[conditions.sensor]\ndelay_steps = 1", "[conditions.sensor]\ndelay = 1", 1), "unknown field"),
    (("episodes = 2\n", "episodes = 2\nepisode = 3\n", 1), "unknown field"),
    (("range_km = [4.0, 5.0]", "range_km = [5.0, 4.0]", 1), "range_km"),
    (("unset = [\"target.heading_deg\"]", "unset = [\"target.heading\"]", 1), "target.heading"),
])
def test_bad_suite_files_are_refused_with_the_field(tmp_path, change, message):
    old, new, count = change
    path = tmp_path / "bad.toml"
    path.write_text(TINY.replace(old, new, count))
    with pytest.raises(SuiteError, match=message):
        load_suite(path)
    with pytest.raises(SuiteError, match="Did you mean 'generalist'"):
        load_suite("generalis")


def test_the_wilson_interval_is_honest_at_the_edges_and_shown_in_the_tables():
    from modpilot.training.suite import compare_markdown, markdown_table, wilson_interval

    low, high = wilson_interval(20, 20)
    assert high == 1.0 and 0.83 < low < 0.84  # 20 of 20: at least 84 % with 95 % confidence
    low, high = wilson_interval(17, 20)
    assert 0.63 < low < 0.65 and 0.94 < high < 0.96
    assert wilson_interval(0, 10)[0] == 0.0
    row = {"condition": "c", "episodes": 20, "success": 0.85, "success_low": low, "success_high": high, "crash": 0,
           "overtake": 2, "near_miss": 0, "timeout": 1, "hold_share": 0.9}
    assert "| 85% | 64-95 % |" in markdown_table([row])
    result = {"pilot": "p", "aircraft": "a", "rows": [row],
              "overall": {"success": 0.85, "episodes": 20, "success_low": low, "success_high": high}}
    assert "**85%** [64-95 %] (held 90%; 2 overtake, 1 timeout)" in compare_markdown([result])


def test_the_robust_suite_spans_the_link_and_rough_air():
    import numpy as np

    from modpilot.sitl.link_spec import LinkFamily
    from modpilot.sitl.sampling import bounds

    robust = load_suite("robust")
    by_kind = {k: [c for c in robust.conditions if c.kinds[0] == k] for k in ("track", "approach")}
    assert len(by_kind["track"]) >= 10 and all(c.episodes == 20 for c in by_kind["track"] if len(c.kinds) == 1)
    assert by_kind["approach"] and all(c.episodes == 10 for c in by_kind["approach"])
    assert any(len(c.kinds) == 2 for c in robust.conditions)  # a chain
    links = [c.link for c in robust.conditions if c.link is not None]
    assert all(isinstance(link, LinkFamily) for link in links)
    assert max(bounds(link.own_delay_s)[1] for link in links) == 1.0
    assert max(bounds(link.target_delay_s)[1] for link in links) == 2.0
    assert {bounds(link.target_report_hz) for link in links} >= {(1.0, 2.0)}
    assert max(link.dropout_s[1] for link in links) == 3.0 and min(link.dropout_s[0] for link in links) == 0.5
    assert max(bounds(link.target_noise_grade)[1] for link in links) >= 3.0
    draws = [c.build_scenario("robust").draw(np.random.default_rng(1)) for c in robust.conditions]
    assert max(d.atmosphere.turbulence.severity for d in draws if d.atmosphere and d.atmosphere.turbulence) >= 5
    evasive = next(d for c, d in zip(robust.conditions, draws) if "evasive" in c.name)
    rates = [s.turn_rate_deg_s for s in evasive.target.segments[1:-1]]
    assert len(rates) == 80 and max(abs(r) for r in rates) <= 4.0 and all(a * b < 0 for a, b in zip(rates, rates[1:]))
    assert sum(s.duration_s for s in evasive.target.segments[:-1]) > 660  # the whole flight: 600 s + 60 s after


@pytest.mark.parametrize("link, message", [
    ("own_delay_s = 1.5", r"conditions\[1\] \('left turn, near, 1 step late'\): field conditions\.link\.own_delay_s "
                          r"= 1\.5: expected 0\.\.1 s"),
    ("target_delay = 1.0", r"Did you mean conditions\.link\.'target_delay_s'"),
    ("dropout_s = [3.0, 0.5]", r"dropout_s = \[3\.0, 0\.5\]: expected a range \[lo, hi\] with lo <= hi; allowed"),
    ("target_report_hz = nan", r"target_report_hz = nan: expected 0\.5\.\.50 Hz"),
])
def test_a_bad_conditions_link_table_is_refused_naming_the_field_and_the_range(tmp_path, link, message):
    path = tmp_path / "bad.toml"
    path.write_text(TINY.replace("[conditions.sensor]\ndelay_steps = 1", f"[conditions.link]\n{link}"))
    with pytest.raises(SuiteError, match=message):
        load_suite(path)
    path.write_text(TINY.replace("[conditions.sensor]\ndelay_steps = 1",
                                 "[conditions.sensor]\ndelay_steps = 1\n[conditions.link]\nown_delay_s = 0.2"))
    with pytest.raises(SuiteError, match=r"\[conditions.sensor\] and \[conditions.link\]: expected one of them"):
        load_suite(path)
