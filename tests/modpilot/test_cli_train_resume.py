"""`modpilot train` as a user runs it: the summary at the end, a resume whose budget is spent, the
budget's meaning in --help, piped progress lines, a misspelt --init-from (real runs, real processes)."""
import json
import subprocess
import sys

import pytest

TINY = ["--mission", "track", "--net-arch", "16", "16", "--learning-starts", "100", "--buffer-size", "1000"]


def train(run_dir, *args):
    r = subprocess.run([sys.executable, "-m", "modpilot", "train", "--run-dir", str(run_dir), *TINY, *args],
                       capture_output=True, text=True, timeout=300)
    return r, r.stdout + r.stderr


@pytest.mark.slow
def test_a_run_ends_with_a_summary_and_a_resume_with_its_budget_spent_says_so_and_writes_nothing(tmp_path):
    run = tmp_path / "run"
    r, out = train(run, "--env-steps", "300")
    assert r.returncode == 0, out
    lines = r.stdout.splitlines()
    stopped = next(i for i, line in enumerate(lines) if line.startswith("stopped: "))
    assert lines[stopped] == "stopped: --env-steps 300 flown"
    assert lines[stopped + 1].startswith("  300 env steps, ") and " episode" in lines[stopped + 1]
    assert "CPU-minutes" in lines[stopped + 1] and "no evaluations" in lines[stopped + 1]
    assert lines[stopped + 2] == (f"  next: modpilot eval {run / 'module'} --episodes 50, or modpilot ship-module "
                                  f"{run} OUT")
    assert lines[-1] == f"module written to {run / 'module'}"
    assert "training: 100% of the budget (--env-steps 300: 300 of 300 env steps" in r.stderr  # piped: plain lines

    module = run / "module" / "module.json"
    checkpoint = run / "checkpoint" / "progress.json"
    stamps = {p: p.stat().st_mtime_ns for p in (module, checkpoint, run / "config.json")}
    r, out = train(run, "--env-steps", "300")  # the README's "run it again to resume", budget spent
    assert r.returncode == 0, out
    first = r.stdout.splitlines()[0]
    assert first == ("stopped: --env-steps 300 flown before this session: nothing to do. The budget counts the "
                     "whole run -- give a larger one to continue (e.g. --env-steps 600), or another --run-dir for "
                     "a new run")
    assert "module written to" not in out and "resuming" not in out  # nothing was trained, nothing rewritten
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps

    r, out = train(run, "--env-steps", "600")  # a larger budget: the run goes on to 600 in all
    assert r.returncode == 0, out
    assert "resuming " in out and "stopped: --env-steps 600 flown" in out
    assert "600 env steps" in out and "(this session: 300 env steps, " in out
    assert json.loads(module.read_text())["env_steps"] == 600


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_cpu_minutes_count_the_whole_run_across_resumes(tmp_path):
    run = tmp_path / "run"
    r, out = train(run, "--env-steps", "200000", "--cpu-minutes", "0.05")
    assert r.returncode == 0, out
    assert "stopped: --cpu-minutes 0.05 spent (" in out
    # the progress follows the limit that stops the run, not the 200,000 env steps it will never reach
    assert "training: 100% of the budget (--cpu-minutes 0.05: " in r.stderr, r.stderr
    assert "of the budget (--env-steps" not in r.stderr
    used = json.loads((run / "checkpoint" / "progress.json").read_text())["cpu_s"] / 60.0
    assert used >= 0.05
    r, out = train(run, "--env-steps", "200000", "--cpu-minutes", "0.05", "--no-progress")  # not "0.05 more"
    assert r.returncode == 0 and "before this session: nothing to do" in out, out
    assert "--cpu-minutes 0.05 spent" in out and "(e.g. --cpu-minutes " in out


def test_help_says_the_budget_is_the_runs_total():
    r = subprocess.run([sys.executable, "-m", "modpilot", "train", "--help"], capture_output=True, text=True,
                       timeout=60)
    text = " ".join(r.stdout.split())
    assert "A total over the whole run, not MIN more" in text
    assert "a resume whose budget is spent says so and trains nothing" in text


def test_a_misspelt_init_from_gets_a_did_you_mean_and_writes_nothing(tmp_path):
    r, out = train(tmp_path / "x", "--init-from", "modules/paper/modul1", "--env-steps", "300")
    assert r.returncode == 2, out
    assert "--init-from: no module 'modules/paper/modul1'" in r.stderr
    assert "Did you mean 'paper/module1'?" in r.stderr  # the words modpilot eval gives
    assert not (tmp_path / "x").exists()
