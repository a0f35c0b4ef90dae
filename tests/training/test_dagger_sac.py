"""A real (tiny) DAgger + SAC run: the critics learn, the actor moves off DAgger's fit, exploration, exact resume."""
import json

import numpy as np
import pytest
import torch

from modpilot.companion.contract import read_contract
from modpilot.companion.learned import NETWORK_FILE, Network
from modpilot.companion.policy import load_pilot
from modpilot.training.config import TrainConfig
from modpilot.training.dagger_runs import dagger_run

pytestmark = pytest.mark.slow
TINY = dict(algo="dagger", aircraft="uav_type1", missions=["track-hold"], reward="task", net_arch=[32, 32],
            learning_rate=1e-3, dagger_episodes=2, dagger_beta=0.0, dagger_gradient_steps=40, eval_every=1,
            eval_episodes=1, env_steps=None, sac_weight=2.5, critic_warmup_steps=30, batch_size=64)


def _run(path, **changes):
    run = dagger_run(TrainConfig(run_dir=str(path), **{**TINY, **changes}), command="test")
    lines = []
    run.run(log=lines.append)
    return run, lines


@pytest.fixture(scope="module")
def two_iterations(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dagger-sac") / "run"
    return folder, *_run(folder, episodes=4)


def test_the_critics_learn_the_reward_and_the_student_explores_on_its_own_flights(two_iterations):
    folder, run, lines = two_iterations
    contract = read_contract(folder / "module")
    assert (contract.kind, contract.algo) == ("learned", "dagger-sac")
    assert contract.hyperparameters["sac_weight"] == 2.5 and "LayerNorm" in contract.hyperparameters["critic"]
    assert any(line.startswith("  sac: critic loss") for line in lines)
    assert np.isfinite(run.critic_loss)
    teacher, student = run.by_teacher, ~run.by_teacher
    assert teacher.sum() > 0 and student.sum() > 0  # iteration 0 the teacher's, iteration 1 (beta 0) the student's
    assert len(run.a) == len(run.x) == len(run.x2) == len(run.r) == len(run.done)
    # the teacher's flights fly its labels; the student's fly its mean action plus noise, not the mean itself
    assert np.array_equal(run.a[teacher], run.y[teacher])
    network = Network.load(folder / "checkpoint" / NETWORK_FILE)
    means = np.array([network.act(x) for x in run.x[student][:50]])
    assert np.abs(run.a[student][:50] - means).max() > 0.01
    # the next features of a step are the features of the step after it, within a flight
    assert np.array_equal(run.x2[0], run.x[1])
    assert run.done.sum() <= 4  # at most one end per flight
    load_pilot(folder / "best")  # a learned module: flies as DAgger's do


def test_the_reward_term_moves_the_actor_away_from_dagger_alone(two_iterations, tmp_path):
    folder, _, _ = two_iterations
    dagger, _ = _run(tmp_path / "d", episodes=4, sac_weight=0.0)
    assert type(dagger).__name__ == "Dagger"
    a = torch.load(folder / "module" / NETWORK_FILE, weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "d" / "module" / NETWORK_FILE, weights_only=True)["state_dict"]
    assert not all(torch.equal(a[k], b[k]) for k in a)


def test_half_of_each_batch_is_the_teachers_flights(two_iterations):
    _, run, _ = two_iterations
    teacher = torch.nonzero(torch.as_tensor(run.by_teacher))[:, 0]
    student = torch.nonzero(~torch.as_tensor(run.by_teacher))[:, 0]
    rows = run._batch(teacher, student).numpy()
    assert len(rows) == 64 and run.by_teacher[rows[:32]].all() and not run.by_teacher[rows[32:]].any()


def test_a_resumed_run_continues_exactly_as_one_that_never_stopped(two_iterations, tmp_path):
    folder, run, _ = two_iterations
    _run(tmp_path / "r", episodes=2)
    resumed, lines = _run(tmp_path / "r", episodes=4)
    assert lines[0].startswith("resuming") and "iteration 1" in lines[0]
    for name in ("a", "r", "x2", "done", "by_teacher"):
        assert np.array_equal(getattr(run, name), getattr(resumed, name))
    a = torch.load(folder / "checkpoint" / "sac.pt", weights_only=True)
    b = torch.load(tmp_path / "r" / "checkpoint" / "sac.pt", weights_only=True)
    assert all(torch.equal(a["critics"][k], b["critics"][k]) for k in a["critics"])
    assert torch.equal(a["log_std"], b["log_std"]) and torch.equal(a["log_alpha"], b["log_alpha"])
    a = torch.load(folder / "module" / NETWORK_FILE, weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "r" / "module" / NETWORK_FILE, weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert json.loads((tmp_path / "r" / "checkpoint" / "state.json").read_text())["iteration"] == 2


def test_a_bad_weight_is_refused_before_anything_is_written(tmp_path):
    for weight in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="sac_weight=.*expected >= 0"):
            _run(tmp_path / "a", episodes=2, sac_weight=weight)
    with pytest.raises(ValueError, match="sac_weight.*: --algo dagger only"):
        TrainConfig(run_dir=str(tmp_path / "b"), algo="sac", sac_weight=1.0).validate()
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_jump_start_the_teacher_flies_the_start_of_a_students_flight_and_hands_over_as_evaluations_hold(tmp_path):
    from modpilot.training.dagger import JUMP_START_HOLDS

    run, _ = _run(tmp_path / "j", episodes=6, jump_start_s=40.0)
    assert read_contract(tmp_path / "j" / "module").hyperparameters["jump_start_s"] == 40.0
    # each student flight: a prefix flown by the teacher (its labels), then the student's own (noisy) actions.
    # A flight ends where a step's next features are not the next row's features.
    ends = np.r_[np.flatnonzero(~np.all(run.x2[:-1] == run.x[1:], axis=1)) + 1, len(run.x)]
    guided = []
    for first, last in zip(np.r_[0, ends[:-1]], ends):
        if run.by_teacher[first]:
            continue
        same = np.all(run.a[first:last] == run.y[first:last], axis=1)
        prefix = int(np.argmin(same)) if not same.all() else len(same)
        assert same[:prefix].all() and not same[prefix:].any()  # one hand-over, never back
        guided.append(prefix)
    assert max(guided) > 0 and max(guided) <= 40.0 / 0.2
    # the horizon: halved at each evaluation within JUMP_START_HOLDS of the best before it
    horizon, best = 40.0, None
    for e in run.state["evaluations"]:
        if best is not None and e["success"] >= best - JUMP_START_HOLDS:
            horizon = horizon / 2 if horizon / 2 >= 0.2 else 0.0
        best = e["success"] if best is None else max(best, e["success"])
    assert run.state["jump_start_s"] == horizon
