"""Issue 17's trips in `modpilot experiment`: the published commands run from a fresh clone (the
`modules` profile takes the shipped modules), and a configuration error is reported once, plainly."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from modpilot.training.experiments import (
    PLAN_FILE,
    ExperimentError,
    check_plan,
    load_plan,
    run_experiments,
)

ROOT = Path(__file__).resolve().parents[2]


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "modpilot", *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_the_modules_profile_flies_the_shipped_modules_without_any_run_folder(tmp_path):
    plan = load_plan()
    plan["profiles"]["modules"]["connected_episodes"] = 1  # the published command flies 100
    results = run_experiments(["3-1"], profile="modules", seed=1, out=tmp_path, plan=plan, progress=False)
    assert [r.id for r in results] == ["1-1", "2-1", "3-1"]
    one, two, chain = results
    assert one.budget == "shipped module modules/paper/module1: 902329 env steps, 178 episodes, 135.0 min"
    assert one.episodes == 178 and two.episodes == 116  # their training records (episodes.csv), tabulated
    assert chain.condition_successes == 1 and chain.extra["handover_rate"] == 1.0  # the real modules fly it
    assert not list(tmp_path.rglob("run"))  # nothing was trained


@pytest.mark.slow
def test_a_training_experiment_of_the_modules_profile_starts_from_the_shipped_actor(tmp_path):
    plan = load_plan()
    plan["profiles"]["modules"].update(train_env_steps=300, buffer_size=1000, connected_episodes=1)
    del plan["profiles"]["modules"]["train_wall_minutes"]
    [_, result] = run_experiments(["3-2"], profile="modules", seed=1, out=tmp_path, plan=plan, progress=False)
    contract = json.loads((tmp_path / "3-2" / "seed-1" / "run" / "module" / "module.json").read_text())
    assert contract["init_from"] == str(ROOT / "modules" / "paper" / "module1")
    assert contract["env_steps"] == 300 and result.id == "3-2"


def _plan_without_the_runs(tmp_path: Path) -> Path:
    """The real plan, its adopted runs pointed at folders that are not there (a fresh machine)."""
    text = PLAN_FILE.read_text().replace("~/modpilot-runs/", str(tmp_path / "gone") + "/")
    path = tmp_path / "plan.toml"
    path.write_text(text)
    return path


def test_a_run_that_is_not_on_this_machine_is_reported_once_plainly(tmp_path):
    out = tmp_path / "out"
    r = run("experiment", "1-2", "--profile", "modules", "--seed", "1", "--out", str(out),
            "--plan", str(_plan_without_the_runs(tmp_path)))
    assert r.returncode == 2
    assert f"experiment 1-2: profile 'modules' adopts the training run {tmp_path / 'gone'}/module2, which is not " \
           "on the local machine" in " ".join(r.stderr.split())
    assert "Traceback" not in r.stderr + r.stdout and "retry" not in r.stderr + r.stdout
    assert not out.exists()  # nothing started


def test_the_wrong_seed_for_the_shipped_modules_says_which_one(tmp_path):
    r = run("experiment", "3-1", "--profile", "modules", "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "trained with seed 1; run this profile with --seed 1" in " ".join(r.stderr.split())


def test_a_bad_plan_is_refused_before_any_run(tmp_path):
    plan = load_plan()
    plan["experiments"]["1-1"]["kind"] = "trian"
    with pytest.raises(ExperimentError, match=r"experiment 1-1: kind 'trian': expected one of \('train'"):
        check_plan(["2-1"], [0], "smoke", plan)
    plan = load_plan()
    plan["profiles"]["modules"]["shipped"]["1-1"] = str(tmp_path / "nothing")
    with pytest.raises(ExperimentError, match="takes the shipped module .*, which is not there"):
        check_plan(["3-1"], [1], "modules", plan)
