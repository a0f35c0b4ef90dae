"""train -> eval through the command line, as a user runs them (real subprocesses)."""
import pytest
import json
import subprocess
import sys


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "modpilot", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_train_then_eval_json(tmp_path):
    run_dir = tmp_path / "m2"
    r = run("train", "--mission", "track", "--run-dir", str(run_dir), "--env-steps", "300",
            "--net-arch", "16", "16", "--learning-starts", "100", "--buffer-size", "1000", "--no-progress")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "module written to" in r.stdout
    r = run("eval", str(run_dir / "module"), "--episodes", "2", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads(r.stdout)
    assert report["episodes"] == 2 and report["missions"] == ["track"]
    assert sum(report["reasons"].values()) == 2


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_bad_inputs_exit_2_with_a_message(tmp_path):
    r = run("eval", str(tmp_path))
    assert r.returncode == 2 and "not a module" in r.stderr
    r = run("train", "--mission", "trak", "--run-dir", str(tmp_path / "x"))
    assert r.returncode == 2 and "Did you mean 'track'" in r.stderr
    assert not (tmp_path / "x").exists()  # nothing written for a bad request
    r = run("experiment", "9-9", "--out", str(tmp_path))
    assert r.returncode == 2 and "unknown experiment" in r.stderr
