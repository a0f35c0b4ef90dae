"""The smoke profile end to end: dependencies, reuse, tables beside the paper's, plots."""
import json

import pytest

from modpilot.training.experiments import ExperimentError, load_plan, order, run_experiments
from modpilot.training.plots import score_curves


def test_dependencies_come_first_and_unknown_ids_are_errors():
    plan = load_plan()
    assert order(["4-1"], plan) == ["1-1", "2-1", "4-1"]
    assert order(["3-2", "2-2"], plan) == ["1-1", "3-2", "2-2"]
    with pytest.raises(ExperimentError, match="unknown experiment '5-1'"):
        order(["5-1"], plan)


@pytest.mark.slow
def test_smoke_plan_runs_and_tabulates(tmp_path):
    results = run_experiments(["2-1", "3-1", "3-2"], profile="smoke", out=tmp_path, progress=False)
    assert [r.id for r in results] == ["1-1", "2-1", "3-1", "3-2"]
    assert all(r.episodes >= 2 for r in results)  # every training run finished episodes: the tables hold numbers
    table = (tmp_path / "results.md").read_text()
    assert "no episode finished" not in table and "nan" not in table
    assert "| 2-1 |" in table and "-283.89 / 1620.16 / 452.16" in table  # the paper's beside ours
    assert (tmp_path / "3-1" / "seed-0" / "trajectory.png").stat().st_size > 10_000
    assert (tmp_path / "2-1" / "seed-0" / "scores.png").stat().st_size > 10_000
    assert (tmp_path / "figure16.png").stat().st_size > 10_000  # 3-1 beside 3-2
    contract = json.loads((tmp_path / "2-1" / "seed-0" / "run" / "module" / "module.json").read_text())
    assert contract["init_from"].endswith("1-1/seed-0/run/module")
    # A second call reuses the finished runs (a sweep resumes without redoing them).
    stamp = (tmp_path / "1-1" / "seed-0" / "result.json").stat().st_mtime_ns
    run_experiments(["2-1"], profile="smoke", out=tmp_path, progress=False)
    assert (tmp_path / "1-1" / "seed-0" / "result.json").stat().st_mtime_ns == stamp


def test_score_plot_has_the_expected_size(tmp_path):
    csv = tmp_path / "e.csv"
    csv.write_text("episode,score,success\n1,10,False\n2,50,True\n3,80,True\n")
    out = score_curves({"run": csv}, tmp_path / "s.png", success_score=60)
    from PIL import Image

    assert Image.open(out).size == (990, 715)


@pytest.mark.slow
def test_a_profile_can_adopt_a_finished_training_run(tmp_path):
    from tests.tiny import tiny_module

    tiny_module(tmp_path / "adopted", "track", env_steps=3200)  # seed 0, at least one episode
    plan = load_plan()
    plan["profiles"]["adopt"] = {"description": "d", "runs": {"1-2": str(tmp_path / "adopted")},
                                 "eval_episodes": 1, "connected_episodes": 1}
    [result] = run_experiments(["1-2"], profile="adopt", out=tmp_path / "out", plan=plan, progress=False)
    assert result.budget.startswith(f"adopted run {tmp_path / 'adopted'}: 3200 env steps")
    assert result.episodes >= 1 and not (tmp_path / "out" / "1-2" / "seed-0" / "run").exists()
    with pytest.raises(ExperimentError, match="trained with seed 0; run this profile with --seed 0"):
        run_experiments(["1-2"], profile="adopt", out=tmp_path / "out2", plan=plan, seed=1, progress=False)


def test_first_sustained_success_finds_the_first_good_window(tmp_path):
    from modpilot.training.plots import first_sustained_success

    csv = tmp_path / "e.csv"
    pattern = [False] * 10 + [True, False] * 10 + [True] * 18 + [False] * 2 + [True] * 5
    csv.write_text("episode,score,success\n" + "".join(f"{i},0,{s}\n" for i, s in enumerate(pattern, 1)))
    # episodes 27-46 are the first 20 with 18 successes (27, 29 and 31-46); 26-45 hold 17
    assert first_sustained_success(csv) == 46
    assert first_sustained_success(csv, rate=1.0) is None
