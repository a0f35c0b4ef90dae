"""`modpilot train`'s defaults: the winning learner for the task's missions, the paper's for the paper's.

Issue 14's measurement (docs/training.md) made a residual over the guidance law the default for
the sustained missions; the paper's missions keep plain SAC and the `finish` reward.
"""
import json
import subprocess
import sys

import pytest

TINY = ["--env-steps", "200", "--net-arch", "16", "16", "--learning-starts", "100", "--buffer-size", "1000",
        "--eval-every", "0", "--no-progress"]


def train(run_dir, *args):
    r = subprocess.run([sys.executable, "-m", "modpilot", "train", "--run-dir", str(run_dir), *args, *TINY],
                       capture_output=True, text=True, timeout=300)
    return r, (json.loads((run_dir / "module" / "module.json").read_text()) if r.returncode == 0 else None)


@pytest.mark.parametrize("mission, base", [("track-hold", "pursuit-track"), ("approach-hold", "pursuit-approach")])
@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_a_sustained_mission_trains_a_residual_over_the_guidance_law_by_default(tmp_path, mission, base):
    r, contract = train(tmp_path / "run", "--mission", mission)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"--residual-over baseline/{base}" in r.stdout and "--reward task" in r.stdout  # said, not hidden
    assert contract["kind"] == "residual" and contract["reward"] == "task" and contract["algo"] == "sac"
    assert (tmp_path / "run" / "module" / "base" / "guidance.toml").is_file()  # self-contained module
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["residual_over"].endswith(f"baseline/{base}") and config["eval_every"] == 0  # 0 as asked
    # the companion flies it with torch alone: no SB3, gymnasium or training code loaded
    probe = ("import sys; from modpilot.companion.policy import load_pilot; "
             f"pilot = load_pilot({str(tmp_path / 'run' / 'module')!r}); "
             "print(type(pilot).__name__, sorted(m for m in ('stable_baselines3', 'gymnasium', "
             "'modpilot.training') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.split() == ["ResidualPilot", "[]"], r.stdout + r.stderr


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_from_scratch_trains_plain_sac_with_the_task_reward(tmp_path):
    r, contract = train(tmp_path / "run", "--mission", "track-hold", "--from-scratch")
    assert r.returncode == 0, r.stdout + r.stderr
    assert contract["kind"] == "sac" and contract["reward"] == "task"
    assert "residual" not in r.stdout


def test_the_paper_missions_keep_plain_sac_and_the_finish_reward(tmp_path):
    r, contract = train(tmp_path / "run", "--mission", "track")
    assert r.returncode == 0, r.stdout + r.stderr
    assert contract["kind"] == "sac" and contract["reward"] == "finish"
    assert "defaults for" not in r.stdout


def test_from_scratch_and_a_residual_base_together_are_refused(tmp_path):
    r, _ = train(tmp_path / "run", "--mission", "track-hold", "--from-scratch",
                 "--residual-over", "baseline/pursuit-track")
    assert r.returncode == 2 and "not allowed with argument" in r.stderr
    assert not (tmp_path / "run").exists()


def test_what_the_user_says_wins_and_only_one_sustained_mission_has_defaults():
    from modpilot.training.config import resolve_defaults

    nothing = {"reward": None, "residual_over": None, "eval_every": None}
    values, taken = resolve_defaults(["track-hold"], {**nothing, "reward": "finish", "eval_every": 0})
    assert values == {"reward": "finish", "residual_over": "baseline/pursuit-track", "eval_every": 0}
    assert taken == {"residual_over": "baseline/pursuit-track"}
    values, taken = resolve_defaults(["track-hold"], nothing, own_start=True)  # --from-scratch / --imitate
    assert values == {"reward": "task", "residual_over": None, "eval_every": 20_000}
    values, taken = resolve_defaults(["approach-hold", "track-hold"], nothing)  # one network, two missions
    assert values == {"reward": "finish", "residual_over": None, "eval_every": 0} and taken == {}
    values, _ = resolve_defaults(["companion/missions/approach-hold.toml"], nothing)  # by path too
    assert values["residual_over"] == "baseline/pursuit-approach"
