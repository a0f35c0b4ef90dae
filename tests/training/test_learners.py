"""The one table of learners (training.learners): every --algo has a row, a runner of the one interface,
and its own group of options in `modpilot train --help`."""
import pytest
import inspect
import subprocess
import sys

from modpilot.training.algorithms import ALGOS
from modpilot.training.config import DAGGER
from modpilot.training.learners import LEARNER_TABLE, runner


def test_every_learner_has_a_row_and_a_runner_of_the_one_interface():
    assert set(LEARNER_TABLE) == set(ALGOS) | {DAGGER}
    for name in LEARNER_TABLE:
        params = inspect.signature(runner(name)).parameters
        assert list(params)[:2] == ["cfg", "command"] and {"log", "display"} <= set(params), name


def _help(*args: str) -> str:
    r = subprocess.run([sys.executable, "-m", "modpilot", "train", *args, "--help"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    return " ".join(r.stdout.split())  # as one line: the help is wrapped to the terminal


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_help_after_algo_shows_the_common_options_and_that_learners_alone():
    everything, ppo, dagger = _help(), _help("--algo", "ppo"), _help("--algo", "dagger")
    for option in ("--ppo-n-steps", "--dagger-beta", "--train-freq", "--run-dir"):
        assert option in everything
    assert "--ppo-n-steps" in ppo and "--envs" in ppo and "--run-dir" in ppo and "--eval-every" in ppo
    assert "--dagger-beta" not in ppo and "--train-freq" not in ppo
    assert "--dagger-beta" in dagger and "--ppo-n-steps" not in dagger
    assert "`modpilot train --algo NAME --help` shows the common options" in everything
