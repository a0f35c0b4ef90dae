"""A real (tiny) DAgger run: the learned module, its evaluation, exact resume, budgets, refusals."""
import csv
import json
import math

import numpy as np
import pytest
import torch

from modpilot.companion.contract import read_contract
from modpilot.companion.learned import NETWORK_FILE
from modpilot.companion.policy import load_pilot
from modpilot.modules import MODULES_DIR
from modpilot.sitl.errors import ScenarioError
from modpilot.training.config import TrainConfig
from modpilot.training.dagger import ITERATION_FIELDS
from modpilot.training.dagger_runs import train_dagger

pytestmark = pytest.mark.slow
TINY = dict(algo="dagger", aircraft="uav_type1", missions=["track-hold"], reward="task", net_arch=[32, 32],
            learning_rate=1e-3, dagger_episodes=2, dagger_gradient_steps=40, eval_every=1, eval_episodes=2,
            env_steps=None)


def _run(path, **changes):
    lines = []
    module = train_dagger(TrainConfig(run_dir=str(path), **{**TINY, **changes}), command="test", log=lines.append)
    return module, lines


@pytest.fixture(scope="module")
def two_iterations(tmp_path_factory):
    run = tmp_path_factory.mktemp("dagger") / "run"
    return run, *_run(run, episodes=4)


def test_the_run_writes_a_learned_module_its_best_and_its_records(two_iterations):
    run, module, lines = two_iterations
    contract = read_contract(module)
    assert (contract.kind, contract.algo, contract.features, contract.flight_mode) == ("learned", "dagger", "ego-v2",
                                                                                       "manual")
    assert contract.episodes == 4 and contract.command == "test"
    assert contract.hyperparameters["teacher"] == "baseline/pursuit-track"  # a shipped name, no machine path
    rows = list(csv.DictReader((run / "iterations.csv").open()))
    assert list(rows[0]) == list(ITERATION_FIELDS) and [r["iteration"] for r in rows] == ["1", "2"]
    assert rows[0]["teacher_flights"] == "2"  # iteration 0: the teacher flies every flight
    assert int(rows[1]["samples"]) > int(rows[0]["samples"])  # the data set aggregates
    evaluations = list(csv.DictReader((run / "evaluations.csv").open()))
    assert len(evaluations) == 2 and float(evaluations[-1]["process_cpu_minutes"]) > 0
    assert read_contract(run / "best").kind == "learned"
    assert json.loads((run / "best" / "evaluation.json").read_text())["episodes"] == 2
    # every evaluated iterate is kept, the best among them byte for byte
    assert sorted(p.name for p in (run / "iterates").iterdir()) == ["eval1", "eval2"]
    best = json.loads((run / "best" / "evaluation.json").read_text())["evaluation"]
    assert (run / "iterates" / f"eval{best}" / NETWORK_FILE).read_bytes() == (run / "best" / NETWORK_FILE).read_bytes()
    stopped = next(line for line in lines if line.startswith("stopped:"))
    assert stopped == "stopped: --episodes 4 flown"
    assert "2 iterations, 4 flights" in lines[-2] and lines[-1].startswith("  next: modpilot eval")
    load_pilot(run / "best")  # flies as shipped


def test_a_resumed_run_continues_exactly_as_one_that_never_stopped(two_iterations, tmp_path):
    run, _, _ = two_iterations
    _run(tmp_path / "r", episodes=2)
    _, lines = _run(tmp_path / "r", episodes=4)
    assert lines[0].startswith("resuming") and "iteration 1" in lines[0]
    for name in ("x", "y"):
        assert np.array_equal(np.load(run / "checkpoint" / "data.npz")[name],
                              np.load(tmp_path / "r" / "checkpoint" / "data.npz")[name])
    a = torch.load(run / "module" / NETWORK_FILE, weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "r" / "module" / NETWORK_FILE, weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    state = json.loads((tmp_path / "r" / "checkpoint" / "state.json").read_text())
    assert state["iteration"] == 2 and len(state["evaluations"]) == 2


def test_a_spent_cpu_budget_stops_a_resume_at_once_and_says_how_much_was_spent(two_iterations):
    run, _, _ = two_iterations
    _, lines = _run(run, episodes=None, env_steps=10**9, cpu_minutes=0.01)
    stopped = next(line for line in lines if line.startswith("stopped:"))
    # said, with how to go on: the budget counts the whole run
    assert stopped.startswith("stopped: --cpu-minutes 0.01 spent") and "nothing to do" in stopped
    assert "give a larger one to continue (e.g. --cpu-minutes" in stopped
    assert json.loads((run / "checkpoint" / "state.json").read_text())["iteration"] == 2  # nothing more flown


def test_a_resume_with_another_configuration_names_what_differs(two_iterations):
    run, _, _ = two_iterations
    with pytest.raises(ValueError, match=r"dagger_beta: 0.5 -> 0.25, dagger_episodes: 2 -> 3; .*--override"):
        _run(run, episodes=6, dagger_episodes=3, dagger_beta=0.25)
    with pytest.raises(ValueError, match=r"net_arch: \[32, 32\] -> \[64, 64\]; net_arch cannot change"):
        _run(run, episodes=6, net_arch=[64, 64], override=True)  # the network's shape: not even with --override
    assert json.loads((run / "checkpoint" / "state.json").read_text())["iteration"] == 2  # nothing flown


def test_an_overridden_resume_goes_on_with_the_new_values_and_says_so(tmp_path):
    _run(tmp_path / "r", episodes=2)
    _, lines = _run(tmp_path / "r", episodes=5, dagger_episodes=3, learning_rate=5e-4, override=True)
    assert lines[1] == "  --override: from iteration 2 on dagger_episodes: 2 -> 3, learning_rate: 0.001 -> 0.0005"
    rows = list(csv.DictReader((tmp_path / "r" / "iterations.csv").open()))
    assert [int(r["episodes"]) for r in rows] == [2, 5]  # the second iteration flew 3 flights
    optimiser = torch.load(tmp_path / "r" / "checkpoint" / "optimiser.pt", weights_only=True)
    assert optimiser["param_groups"][0]["lr"] == 5e-4  # Adam's moments resumed, its step the new one
    assert json.loads((tmp_path / "r" / "config.json").read_text())["dagger_episodes"] == 3


def test_the_same_teacher_named_by_another_path_resumes_the_run(tmp_path, monkeypatch):
    _run(tmp_path / "r", episodes=2, teacher=str(MODULES_DIR / "baseline" / "pursuit-track"))
    monkeypatch.chdir(MODULES_DIR)  # now a folder relative to here
    _, lines = _run(tmp_path / "r", episodes=4, teacher="baseline/pursuit-track")
    assert lines[0].startswith("resuming") and "iteration 1" in lines[0]


def test_a_run_saved_before_a_field_existed_resumes_with_its_default(tmp_path):
    _run(tmp_path / "r", episodes=2)
    config = tmp_path / "r" / "config.json"
    saved = json.loads(config.read_text())
    del saved["dagger_epochs"], saved["scenario"]  # as an older modpilot wrote it
    config.write_text(json.dumps(saved))
    _, lines = _run(tmp_path / "r", episodes=4)
    assert lines[0].startswith("resuming")
    with pytest.raises(ValueError, match=r"dagger_epochs: 0.0 -> 2.0"):  # the default stands for the missing field
        _run(tmp_path / "r", episodes=6, dagger_epochs=2.0)


def test_bad_options_are_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ValueError, match="features='ego'"):
        _run(tmp_path / "a", episodes=2, features="ego")
    with pytest.raises(ValueError, match="one module for one mission"):
        _run(tmp_path / "b", episodes=2, missions=["approach-hold", "track-hold"])
    for epochs in (-1.0, float("nan"), 1e6):
        with pytest.raises(ValueError, match="dagger_epochs=.*passes over the data"):
            _run(tmp_path / "c", episodes=2, dagger_epochs=epochs)
    assert not any((tmp_path / n).exists() for n in "abc")


def test_epochs_make_the_fit_grow_with_the_data_set(tmp_path):
    from modpilot.training.dagger import BATCH_SIZE, Dagger

    fixed = Dagger(TrainConfig(run_dir=str(tmp_path / "a"), **{**TINY, "episodes": 2}))
    growing = Dagger(TrainConfig(run_dir=str(tmp_path / "b"), **{**TINY, "episodes": 2, "dagger_epochs": 2.0}))
    assert fixed.fit_steps(10**6) == 40  # the steps alone, whatever the data
    assert growing.fit_steps(10) == 40  # a small data set: the steps are the floor
    assert growing.fit_steps(100 * BATCH_SIZE) == 200  # 2 passes over 100 minibatches
    _run(tmp_path / "c", episodes=2, dagger_episodes=1, dagger_epochs=2.0)
    assert read_contract(tmp_path / "c" / "module").hyperparameters["dagger_epochs"] == 2.0


def test_a_learned_module_ships_with_its_network_records_and_a_card_that_says_what_flies(two_iterations, tmp_path):
    from modpilot.training.ship import ship_module

    run, _, _ = two_iterations
    out = ship_module(run, tmp_path / "shipped", title="type 1, tracking", episodes=2, snapshot="best")
    assert {"module.json", "network.pt", "iterations.csv", "evaluations.csv", "learning_curve.png",
            "selection.json", "eval.json", "MODEL_CARD.md"} <= {p.name for p in out.iterdir()}
    card = (out / "MODEL_CARD.md").read_text()
    assert "the network decides every action" in card and "`ego-v2`" in card and "flight mode: `manual`" in card
    assert "taught by `baseline/pursuit-track`" in card
    assert load_pilot(out).contract.kind == "learned"


def test_an_evaluated_iterate_ships_with_its_own_selection_and_a_bad_one_is_named(two_iterations, tmp_path):
    """--snapshot iterates/evalN: an iterate picked on other seeds ships as best/ does, its evaluation its own."""
    from modpilot.companion.contract import ModuleError
    from modpilot.training.ship import ship_module

    run, _, _ = two_iterations
    out = ship_module(run, tmp_path / "first", episodes=1, snapshot="iterates/eval1")
    assert json.loads((out / "selection.json").read_text())["evaluation"] == 1
    assert (out / "network.pt").read_bytes() == (run / "iterates" / "eval1" / "network.pt").read_bytes()
    assert "selected by evaluation 1" in (out / "MODEL_CARD.md").read_text()
    with pytest.raises(ModuleError, match=r"no iterates/eval9; its evaluated iterates: eval1, eval2"):
        ship_module(run, tmp_path / "ninth", episodes=1, snapshot="iterates/eval9")
    with pytest.raises(ModuleError, match=r"expected one of \('module', 'best'\) or iterates/evalN"):
        ship_module(run, tmp_path / "other", episodes=1, snapshot="../module")
    assert not (tmp_path / "ninth").exists() and not (tmp_path / "other").exists()


def test_a_transfer_ships_with_its_start_named_as_the_checkout_does(two_iterations, tmp_path):
    """--init-from learned/...: the card and module.json name the start relative to the checkout, no machine path."""
    import shutil

    from modpilot.training.ship import ship_module

    run = tmp_path / "run"
    shutil.copytree(two_iterations[0], run)
    contract = json.loads((run / "module" / "module.json").read_text())
    contract["init_from"] = str(MODULES_DIR / "learned" / "type1-approach")
    (run / "module" / "module.json").write_text(json.dumps(contract))
    out = ship_module(run, tmp_path / "shipped", episodes=1)
    assert json.loads((out / "module.json").read_text())["init_from"] == "modules/learned/type1-approach"
    assert "- initialised from: modules/learned/type1-approach\n" in (out / "MODEL_CARD.md").read_text()


def test_a_privileged_teacher_labels_from_the_truth_while_the_student_sees_the_link(tmp_path):
    late = '{"own_delay_s": 1.0, "target_delay_s": 1.0}'
    runs = {}
    for name, changes in {"perfect": {}, "late": {"link": [late]},
                          "privileged": {"link": [late], "privileged_teacher": True}}.items():
        _run(tmp_path / name, episodes=1, dagger_episodes=1, eval_episodes=1, **changes)
        runs[name] = np.load(tmp_path / name / "checkpoint" / "data.npz")
    # iteration 0 is the teacher's flight: on the truth it flies (and labels) the perfect flight exactly ...
    assert np.array_equal(runs["privileged"]["y"], runs["perfect"]["y"])
    assert not np.array_equal(runs["privileged"]["x"], runs["perfect"]["x"])  # ... which the student sees late
    assert runs["late"]["y"].shape != runs["perfect"]["y"].shape or not np.array_equal(runs["late"]["y"],
                                                                                       runs["perfect"]["y"])
    card = read_contract(tmp_path / "privileged" / "module").hyperparameters
    assert card["link"] == [late] and card["privileged_teacher"] is True
    from modpilot.training.ship import ship_module

    text = (ship_module(tmp_path / "privileged", tmp_path / "shipped", title="t", episodes=1) / "MODEL_CARD.md").read_text()
    assert f"over the link families `{late}`" in text and "privileged" in text  # the card says how it was taught


def test_link_options_are_checked_before_anything_is_written(tmp_path):
    from modpilot.sitl.errors import LinkError

    with pytest.raises(LinkError, match="own_delay_s"):
        _run(tmp_path / "a", episodes=2, link=['{"own_delay_s": 3.0}'])
    with pytest.raises(ValueError, match="choose one"):
        _run(tmp_path / "b", episodes=2, link=["degraded"], sensor_mix=True)
    with pytest.raises(ValueError, match="give link"):
        _run(tmp_path / "c", episodes=2, privileged_teacher=True)
    with pytest.raises(ValueError, match="--algo dagger only"):
        TrainConfig(**{**TINY, "algo": "sac", "episodes": 2, "link": ["degraded"]}, run_dir=str(tmp_path / "d")).validate()
    with pytest.raises(ScenarioError, match="track-any-ruff"):
        _run(tmp_path / "e", episodes=2, scenario="track-any-ruff")
    with pytest.raises(ValueError, match="--algo dagger only"):
        TrainConfig(**{**TINY, "algo": "sac", "episodes": 2, "scenario": "track-any-rough"},
                    run_dir=str(tmp_path / "f")).validate()
    assert not any((tmp_path / n).exists() for n in "abcdef")


def test_a_run_over_another_family_flies_it_and_its_card_says_so(tmp_path):
    from modpilot.training.ship import ship_module

    _run(tmp_path / "rough", episodes=1, dagger_episodes=1, eval_episodes=1, scenario="track-any-rough")
    _run(tmp_path / "plain", episodes=1, dagger_episodes=1, eval_episodes=1)
    rough, plain = (np.load(tmp_path / n / "checkpoint" / "data.npz")["y"] for n in ("rough", "plain"))
    assert rough.shape != plain.shape or not np.array_equal(rough, plain)  # the same seed, another family's flight
    assert read_contract(tmp_path / "rough" / "module").hyperparameters["scenario"] == "track-any-rough"
    card = (ship_module(tmp_path / "rough", tmp_path / "shipped", title="t", episodes=1) / "MODEL_CARD.md").read_text()
    assert "drawn from the family `track-any-rough`" in card


def test_mirror_adds_each_labelled_state_reflected_and_the_card_says_so(tmp_path):
    from modpilot.companion.action import ACTION_MIRROR
    from modpilot.companion.features import make_features
    from modpilot.training.ship import ship_module

    _run(tmp_path / "plain", episodes=1, dagger_episodes=1, eval_episodes=1)
    _run(tmp_path / "mirror", episodes=1, dagger_episodes=1, eval_episodes=1, dagger_mirror=True)
    plain, mirror = (np.load(tmp_path / n / "checkpoint" / "data.npz") for n in ("plain", "mirror"))
    n = len(plain["x"])
    assert len(mirror["x"]) == 2 * n  # the flight, then its image
    assert np.array_equal(mirror["x"][:n], plain["x"]) and np.array_equal(mirror["y"][:n], plain["y"])
    signs = make_features("ego-v2").mirror.astype(np.float32)
    assert np.array_equal(mirror["x"][n:], plain["x"] * signs)
    assert np.array_equal(mirror["y"][n:], plain["y"] * ACTION_MIRROR)
    # the turning flight's roll labels: both signs after the mirror, and the mean roll label cancels
    assert abs(mirror["y"][:, 0].mean()) < 1e-6 < abs(plain["y"][:, 0].mean())
    assert read_contract(tmp_path / "mirror" / "module").hyperparameters["dagger_mirror"] is True
    card = (ship_module(tmp_path / "mirror", tmp_path / "shipped", title="t", episodes=1) / "MODEL_CARD.md").read_text()
    assert "and its left-right mirror image" in card


def test_iterates_join_in_an_ensemble_that_flies_the_mean_of_their_actions(two_iterations, tmp_path):
    from modpilot.companion.contract import ModuleError
    from modpilot.companion.features import make_features
    from modpilot.companion.learned import Ensemble, load_network
    from modpilot.training.ensemble import make_ensemble
    from modpilot.training.env import MissionEnv

    run, _, _ = two_iterations
    members = [run / "iterates" / "eval1", run / "iterates" / "eval2"]
    out = make_ensemble(members, tmp_path / "ens", title="two iterates")
    ensemble = load_network(out / NETWORK_FILE)
    assert isinstance(ensemble, Ensemble) and len(ensemble.members) == 2
    contract = read_contract(out)
    assert contract.kind == "learned" and len(contract.hyperparameters["ensemble_of"]) == 2
    card = (out / "MODEL_CARD.md").read_text()
    assert "an ensemble of 2 networks" in card and "iterates/eval1" in card
    networks = [load_network(m / NETWORK_FILE) for m in members]
    joined = load_pilot(out)
    features = make_features(contract.features, joined.features.step_s)  # the features the members see
    env = MissionEnv("uav_type1", ["track-hold"], reward="task")
    obs, _ = env.reset(seed=3)
    joined.reset(trim_throttle=env.world.trim.throttle_norm)
    features.reset(env.world.trim.throttle_norm)
    spread = 0.0
    for _ in range(10):
        x = features(obs)
        alone = np.array([n.act(x) for n in networks])
        action = joined.act(obs)
        assert np.allclose(action, alone.mean(axis=0), atol=1e-6)
        spread = max(spread, float(np.abs(alone[0] - alone[1]).max()))
        features.record(action)
        obs, *_ = env.step(action)
    assert spread > 1e-3  # the members differ: the mean is not one of them
    env.close()
    with pytest.raises(ModuleError, match="already an ensemble"):
        make_ensemble([out, members[0]], tmp_path / "again")
    with pytest.raises(ModuleError, match="at least 2"):
        make_ensemble(members[:1], tmp_path / "one")
    with pytest.raises(ModuleError, match="one module given 2 times"):
        make_ensemble([members[0], members[0]], tmp_path / "same")
    with pytest.raises(ModuleError, match="expected one network"):
        train_dagger(TrainConfig(run_dir=str(tmp_path / "warm"), init_from=str(out), **{**TINY, "episodes": 2}))


def test_a_decision_period_holds_the_action_in_training_and_in_the_shipped_module(tmp_path):
    from modpilot.companion.contract import ModuleError
    from modpilot.training.env import MissionEnv
    from modpilot.training.ship import ship_module

    _run(tmp_path / "held", episodes=1, dagger_episodes=1, eval_episodes=1, action_repeat=3)
    module = tmp_path / "held" / "module"
    assert read_contract(module).action_repeat == 3
    pilot = load_pilot(module)
    env = MissionEnv("uav_type1", ["track-hold"], reward="task")
    obs, _ = env.reset(seed=3)
    pilot.reset(trim_throttle=env.world.trim.throttle_norm)
    actions = []
    for _ in range(12):
        actions.append(pilot.act(obs))
        obs, *_ = env.step(actions[-1])
    env.close()
    assert all(np.array_equal(a, actions[i - i % 3]) for i, a in enumerate(actions))  # held for 3 steps
    assert all(not np.array_equal(actions[i], actions[i - 1]) for i in (3, 6, 9))  # and decided anew
    card = (ship_module(tmp_path / "held", tmp_path / "shipped", title="t", episodes=1) / "MODEL_CARD.md").read_text()
    assert "a decision every 3 agent steps (0.6 s)" in card
    broken = json.loads((module / "module.json").read_text())
    (module / "module.json").write_text(json.dumps({**broken, "action_repeat": 0}))
    with pytest.raises(ModuleError, match="action_repeat = 0: expected a whole number of agent steps >= 1"):
        read_contract(module)
    for bad in (0, 2.5):
        with pytest.raises(ValueError, match="action_repeat=.*expected a whole number"):
            _run(tmp_path / "bad", episodes=1, action_repeat=bad)
    with pytest.raises(ValueError, match="action_repeat.*: --algo dagger only"):
        TrainConfig(run_dir=str(tmp_path / "sac"), algo="sac", missions=["track-hold"], action_repeat=2).validate()
    assert not (tmp_path / "bad").exists() and not (tmp_path / "sac").exists()


def test_a_range_curriculum_trains_over_the_gentle_family_and_widens_it_as_evaluations_hold(tmp_path):
    from modpilot.training.dagger import Dagger

    module, lines = _run(tmp_path / "c", episodes=4, scenario="track-any-rough", range_curriculum=0.5)
    state = json.loads((tmp_path / "c" / "checkpoint" / "state.json").read_text())
    first, second = state["evaluations"]
    assert second["success"] >= first["success"] - 0.04  # the second evaluation holds (the first sets the best)
    assert state["reach"] == 1.0  # 0.5, then 0.5 more
    assert sum("training flights now draw 100% of the family's difficulty ranges" in line for line in lines) == 1
    assert read_contract(module).hyperparameters["range_curriculum"] == 0.5
    run = Dagger(TrainConfig(run_dir=str(tmp_path / "d"), **{**TINY, "episodes": 2, "scenario": "track-any-rough",
                                                              "range_curriculum": 0.25}))
    training, evaluation = (run._env(training=t) for t in (True, False))
    assert training.world.scenario.atmosphere.wind["wind_speed_kt"].hi == 20.0  # a quarter of 0-80 kt
    assert evaluation.world.scenario.atmosphere.wind["wind_speed_kt"].hi == 80.0  # judged on the whole family
    for bad in (1.5, -0.1, math.nan):
        with pytest.raises(ValueError, match="range_curriculum=.*expected a share 0 < R <= 1"):
            _run(tmp_path / "bad", episodes=1, range_curriculum=bad)
    with pytest.raises(ValueError, match="range_curriculum: --algo dagger only"):
        TrainConfig(run_dir=str(tmp_path / "sac"), algo="sac", missions=["track-hold"], range_curriculum=0.5).validate()
    assert not (tmp_path / "bad").exists() and not (tmp_path / "sac").exists()


def test_the_next_line_flies_the_runs_own_evaluation_flights_over_its_scenario_and_link(tmp_path):
    import shlex
    import subprocess
    import sys

    _, lines = _run(tmp_path / "run", episodes=2, scenario="track-any", link=["gentle", "degraded"], eval_episodes=3)
    command = shlex.split(lines[-1].removeprefix("  next: ").split(" (its evaluation's flights)")[0])
    assert command[:2] == ["modpilot", "eval"] and command[command.index("--link") + 1:] == ["gentle", "degraded"]
    result = subprocess.run([sys.executable, "-m", *command, "--json"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    evaluation = json.loads((tmp_path / "run" / "best" / "evaluation.json").read_text())
    assert report["episodes"] == evaluation["episodes"] == 3 and report["seed"] == evaluation["seeds"][0]
    assert report["success_rate"] == evaluation["success"]
    assert report["mean_score"] == pytest.approx(evaluation["mean_score"], rel=1e-9)  # the same flights, not alike ones
    assert {k: report["reasons"].get(k, 0) for k in ("crash", "overtake", "near_miss", "timeout")} == \
        {k: evaluation[k] for k in ("crash", "overtake", "near_miss", "timeout")}
