"""The plan suite: random plans drawn from their seed, flown in-process with real JSBSim by the shipped plan
graph, judged item by item by the vehicle's rules; its command's tables."""
import subprocess
import sys

import numpy as np
import pytest

from modpilot.companion.plan_pilot import RELATIVE_FRAMES
from modpilot.modules import MODULES_DIR
from modpilot.training.plan_suite import (ALT_RANGE_M, condition_table, item_table, load_plan_suite, random_plan,
                                          run_plan_suite)
from modpilot.training.suite import SuiteError, load_suite

HOME = (4.5, 3.5, 7620.0)


def test_random_plans_are_3_to_8_items_with_at_most_one_follow_and_the_same_for_the_same_seed():
    plans = [random_plan(np.random.default_rng(seed), HOME) for seed in range(200)]
    assert {len(p) for p in plans} == set(range(3, 9))
    assert all(sum(e.kind == "follow" for e in p) <= 1 for p in plans)
    assert {p[-1].kind for p in plans} == {"return", "waypoint"}
    kinds = {e.kind for p in plans for e in p}
    assert kinds == {"waypoint", "loiter", "change_speed", "follow", "return"}
    for p in plans:
        for e in p:
            if e.frame in RELATIVE_FRAMES:
                assert ALT_RANGE_M[0] <= e.z + HOME[2] <= ALT_RANGE_M[1]
            if e.kind == "loiter":
                assert 2500.0 <= abs(e.param3) <= 5000.0 and e.param1 > 0
    assert random_plan(np.random.default_rng(7), HOME) == random_plan(np.random.default_rng(7), HOME)


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_a_plan_of_each_condition_flies_every_item_and_the_tables_count_it():
    suite = load_plan_suite("waypoints")
    assert [c.link for c in suite.conditions] == [None, "gentle", "gentle", "degraded"]
    rows = run_plan_suite(suite, ["uav_type1"], {"uav_type1": str(MODULES_DIR / "type1-plan.toml")}, flights=1,
                          seed=60_001)
    assert len(rows) == 4 and all(r["kinds"] == rows[0]["kinds"] for r in rows)  # the same plan in each condition
    assert all(all(r["reached"]) and r["complete"] and not r["crash"] for r in rows), rows
    conditions = condition_table(rows)
    assert [c["complete"] for c in conditions] == [1, 1, 1, 1] and sum(c["crash"] for c in conditions) == 0
    items = item_table(rows)
    assert sum(i["items"] for i in items) == 4 * len(rows[0]["kinds"]) and all(i["share"] == 1.0 for i in items)


def test_the_command_prints_both_tables_and_a_plan_suite_is_not_a_mission_suite(tmp_path):
    out = subprocess.run([sys.executable, "-m", "modpilot", "plan-suite", "--aircraft", "uav_type2", "--flights", "1",
                          "--markdown", str(tmp_path / "t.md")], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "every item reached" in out.stdout and "per item kind" in out.stdout
    assert (tmp_path / "t.md").read_text().startswith("**plan suite waypoints**: 4 plans")
    with pytest.raises(SuiteError, match="is a plan suite .*modpilot plan-suite --suite waypoints"):
        load_suite("waypoints")
    with pytest.raises(ValueError, match='expected kind = "plans"'):
        load_plan_suite("generalist")
