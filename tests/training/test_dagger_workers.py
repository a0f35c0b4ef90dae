"""--workers N: a DAgger run's flights in forked processes fly the same run, and its CPU counts them."""
import csv
import json
import time

import numpy as np
import pytest
import torch

from modpilot.companion.learned import NETWORK_FILE
from modpilot.training.config import TrainConfig
from modpilot.training.dagger_runs import train_dagger
from modpilot.training.dagger_workers import fly_all, process_cpu_s

TINY = dict(algo="dagger", aircraft="uav_type1", missions=["track-hold"], reward="task", net_arch=[32, 32],
            learning_rate=1e-3, dagger_episodes=3, dagger_gradient_steps=40, eval_every=1, eval_episodes=3,
            env_steps=None, episodes=6, sensor_mix=True, dagger_beta=0.5)


def _run(path, **changes):
    lines = []
    train_dagger(TrainConfig(run_dir=str(path), **{**TINY, **changes}), command="test", log=lines.append)
    return path


@pytest.mark.slow
def test_two_workers_fly_the_run_one_process_flies(tmp_path):
    one, two = _run(tmp_path / "one"), _run(tmp_path / "two", workers=2)
    for name in ("x", "y"):  # the same flights, labels and order
        assert np.array_equal(np.load(one / "checkpoint" / "data.npz")[name],
                              np.load(two / "checkpoint" / "data.npz")[name])
    a = torch.load(one / "module" / NETWORK_FILE, weights_only=True)["state_dict"]
    b = torch.load(two / "module" / NETWORK_FILE, weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    rows = [list(csv.DictReader((run / "iterations.csv").open())) for run in (one, two)]
    assert [r["student_flights"] for r in rows[0]] == [r["student_flights"] for r in rows[1]]
    assert sum(int(r["student_flights"]) for r in rows[0]) > 0  # a student flew: its flights were parallel too
    same = ("env_steps", "success", "crash", "overtake", "near_miss", "timeout")
    evaluations = [[{k: r[k] for k in same} for r in csv.DictReader((run / "evaluations.csv").open())]
                   for run in (one, two)]
    assert evaluations[0] == evaluations[1] and len(evaluations[0]) == 2
    state = json.loads((two / "checkpoint" / "state.json").read_text())
    assert state["cpu_s"] > 0


class _Burner:
    def burn(self, seconds: float) -> int:
        end = time.process_time() + seconds
        n = 0
        while time.process_time() < end:
            n += 1
        return n


def test_the_workers_cpu_counts_in_the_run_s_and_results_come_back_in_order():
    before_own, before = time.process_time(), process_cpu_s()
    results = fly_all(_Burner(), "burn", [(0.3,), (0.3,), (0.01,)], workers=2, check_stop=lambda: None)
    assert len(results) == 3 and all(n > 0 for n in results) and results[0] > results[2]
    assert process_cpu_s() - before >= 0.55  # both workers' 0.3 s
    assert time.process_time() - before_own < 0.3  # ... which this process did not spend itself


class _Stop(Exception):
    pass


def test_a_stop_while_the_workers_fly_ends_them_and_is_raised():
    calls = {"n": 0}

    def check():
        calls["n"] += 1
        if calls["n"] > 2:
            raise _Stop

    started = time.perf_counter()
    with pytest.raises(_Stop):
        fly_all(_Burner(), "burn", [(30.0,), (30.0,)], workers=2, check_stop=check)
    assert time.perf_counter() - started < 10.0  # not the workers' 30 s


@pytest.mark.parametrize("changes, says", [
    (dict(workers=0), "workers=0: expected a whole number of processes, 1 to 64"),
    (dict(workers=2, sac_weight=0.5), "fly --sac-weight runs with --workers 1"),
    # SAC's workers step its --envs envs (training.vector): more workers than envs cannot be
    (dict(algo="sac", workers=2, missions=["track-hold"], sensor_mix=False, dagger_beta=0.5),
     "workers=2: expected 1 to envs"),
])
def test_bad_workers_are_refused_before_anything_is_written(tmp_path, changes, says):
    with pytest.raises(ValueError, match=says.replace("(", r"\(").replace("-", "-")):
        TrainConfig(run_dir=str(tmp_path / "run"), **{**TINY, **changes}).validate()
    assert not (tmp_path / "run").exists()
