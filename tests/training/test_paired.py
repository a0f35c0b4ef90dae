"""training.paired and `modpilot suite-compare --paired`: flights paired by condition and seed, the paired
difference with its bootstrap interval, McNemar's exact test, the medians on the ties."""
import json
import subprocess
import sys

import pytest

from modpilot.training.paired import PairingError, bootstrap_interval, compare_results, mcnemar_p


def _flight(seed: int, success: bool, t: float = 100.0) -> dict:
    return {"seed": seed, "success": success, "reason": "success" if success else "near_miss",
            "time_to_success_s": t if success else None, "hold_share": 1.0 if success else None,
            "closest_after_success_m": 1500.0 if success else None, "stick_rate_per_s": 0.1, "fuel_used_kg": 20.0}


def _result(pilot: str, outcomes: dict[str, list[bool]], t: float = 100.0, seed: int = 50_000) -> dict:
    episodes = {name: [_flight(seed + 1000 * c + i, ok, t) for i, ok in enumerate(flags)]
                for c, (name, flags) in enumerate(outcomes.items())}
    return {"suite": "robust", "seed": seed, "pilot": pilot, "aircraft": "uav_type1", "rows": [], "episodes": episodes}


def test_mcnemar_exact_p_values():
    assert mcnemar_p(0, 0) == 1.0
    assert mcnemar_p(0, 6) == pytest.approx(2 / 64)  # 6 discordant flights all one way: 2 x 0.5^6
    assert mcnemar_p(3, 3) == 1.0
    assert mcnemar_p(1, 9) == pytest.approx(2 * 11 / 1024)


def test_the_paired_difference_counts_only_what_changed_flight_by_flight():
    a = _result("law", {"rough air": [True] * 18 + [False] * 2, "link": [True] * 20}, t=200.0)
    b = _result("learned", {"rough air": [True] * 20, "link": [True] * 19 + [False]}, t=150.0)
    c = compare_results(a, b)
    rough, link, whole = c["conditions"]["rough air"], c["conditions"]["link"], c["overall"]
    assert (rough["a_only"], rough["b_only"], rough["difference"]) == (0, 2, pytest.approx(0.1))
    assert (link["a_only"], link["b_only"], link["difference"]) == (1, 0, pytest.approx(-0.05))
    assert whole["flights"] == 40 and whole["difference"] == pytest.approx(0.025)
    low, high = whole["interval"]
    assert low < 0.025 < high and -0.1 < low and high < 0.15
    assert whole["ties"] == 37 and whole["time_to_success_s"] == (200.0, 150.0)
    assert compare_results(a, b) == c  # a seeded bootstrap: the same files give the same interval


def test_identical_pilots_differ_by_exactly_nothing():
    a = _result("law", {"x": [True, False, True, True]})
    whole = compare_results(a, a)["overall"]
    assert whole["difference"] == 0.0 and whole["interval"] == (0.0, 0.0) and whole["mcnemar_p"] == 1.0


def test_the_interval_narrows_with_more_pairs():
    import numpy as np

    few = bootstrap_interval([np.array([1.0, 0.0] * 10)])
    many = bootstrap_interval([np.array([1.0, 0.0] * 1000)])
    assert (many[1] - many[0]) < (few[1] - few[0]) / 5


def test_results_of_other_seeds_or_suites_are_not_paired():
    a = _result("law", {"x": [True]})
    with pytest.raises(PairingError, match="seed 50000 and 60000"):
        compare_results(a, _result("learned", {"x": [True]}, seed=60_000))
    with pytest.raises(PairingError, match="no condition flown on the same seeds"):
        compare_results(a, _result("learned", {"y": [True]}))
    with pytest.raises(PairingError, match="holds no flights"):
        compare_results(a, {k: v for k, v in a.items() if k != "episodes"})


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_suite_compare_paired_prints_the_table_and_json(tmp_path):
    for name, result in (("law", _result("law", {"x": [True] * 9 + [False]})),
                         ("learned", _result("learned", {"x": [True] * 10}))):
        (tmp_path / name).mkdir()
        (tmp_path / name / "suite.json").write_text(json.dumps(result))
    cmd = [sys.executable, "-m", "modpilot", "suite-compare", "--paired", str(tmp_path / "law"),
           str(tmp_path / "learned")]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "| **overall** | **10** | **90.0 %** | **100.0 %** | **+10.0** |" in out.stdout
    data = json.loads(subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=120).stdout)
    assert data["overall"]["b_only"] == 1 and data["overall"]["a_only"] == 0
    three = subprocess.run(cmd + [str(tmp_path / "law")], capture_output=True, text=True, timeout=120)
    assert three.returncode != 0 and "compares two folders" in three.stderr
