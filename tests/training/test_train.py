"""A real (tiny) SAC training run: budget, CSV, checkpoints, resume, transfer, contracts."""
import csv
import json
import re

import pytest
from stable_baselines3 import SAC

from modpilot.companion.missions import load_mission
from modpilot.training.modules import ModuleError, check_contract, load_model, read_contract
from modpilot.training.train import EPISODE_FIELDS, TrainConfig, train

TINY = dict(aircraft="uav_type1", missions=["track"], net_arch=[32, 32], learning_starts=100,
            batch_size=64, buffer_size=5_000, train_freq=4, checkpoint_every=500)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    cfg = TrainConfig(run_dir=str(run), env_steps=1_200, **TINY)
    return run, train(cfg, command="test", progress_bar=False)


def test_run_folder_holds_the_module_the_csv_and_a_checkpoint(trained):
    run, module = trained
    contract = read_contract(module)
    assert contract.aircraft == "uav_type1" and contract.missions == ["track"]
    assert contract.env_steps == 1_200 and contract.command == "test"
    progress = json.loads((run / "checkpoint" / "progress.json").read_text())
    assert progress["env_steps"] == 1_200
    assert (run / "checkpoint" / "replay_buffer.pkl").stat().st_size > 0
    rows = list(csv.DictReader((run / "episodes.csv").open()))
    assert list(rows[0]) == list(EPISODE_FIELDS)
    assert [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    assert contract.episodes == len(rows)
    assert any((run / "tb").rglob("events.out.tfevents*"))
    curriculum = json.loads((run / "checkpoint" / "curriculum.json").read_text())
    assert curriculum["episodes"] == len(rows)  # the curriculum state is saved with the checkpoint
    assert curriculum["zone_m"] == pytest.approx(float(rows[-1]["zone_km"]) * 1000 - 20 * curriculum["successes"]
                                                 if curriculum["successes"] else 4600.0)


def test_resume_continues_where_it_stopped(trained, tmp_path):
    run, _ = trained
    before = list(csv.DictReader((run / "episodes.csv").open()))
    cpu_before = json.loads((run / "checkpoint" / "progress.json").read_text())["cpu_s"]
    module = train(TrainConfig(run_dir=str(run), env_steps=2_000, **TINY), command="test", progress_bar=False)
    contract = read_contract(module)
    assert contract.env_steps == 2_000
    # the process's CPU time is carried over the resume (the measure of bench/learning_speed.py)
    assert json.loads((run / "checkpoint" / "progress.json").read_text())["cpu_s"] > cpu_before > 0
    after = list(csv.DictReader((run / "episodes.csv").open()))
    assert after[: len(before)] == before  # nothing lost or redone
    assert int(after[-1]["env_steps"]) <= 2_000


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_a_cpu_minute_budget_stops_the_run_before_its_env_steps(tmp_path):
    cfg = TrainConfig(run_dir=str(tmp_path / "run"), env_steps=100_000, cpu_minutes=0.1, **TINY)
    module = train(cfg, command="test", progress_bar=False)
    progress = json.loads((tmp_path / "run" / "checkpoint" / "progress.json").read_text())
    assert 6.0 <= progress["cpu_s"] < 30.0 and progress["env_steps"] < 100_000
    assert read_contract(module).env_steps == progress["env_steps"]
    with pytest.raises(ValueError, match="minutes > 0"):
        train(TrainConfig(run_dir=str(tmp_path / "bad"), cpu_minutes=0, **TINY), progress_bar=False)


def test_resume_with_other_options_is_refused_with_the_fields_unless_overridden(trained, tmp_path):
    run, _ = trained
    before = (run / "checkpoint" / "progress.json").read_text()
    with pytest.raises(ValueError, match=r"another config: sensor_mix: False -> True; .*give --override"):
        train(TrainConfig(run_dir=str(run), env_steps=3_000, **{**TINY, "sensor_mix": True}), progress_bar=False)
    # SB3's hyperparameters live in its saved model: not even --override changes them
    with pytest.raises(ValueError, match=r"train_freq: 4 -> 1; train_freq cannot change .* not even with --override"):
        train(TrainConfig(run_dir=str(run), env_steps=3_000, override=True, **{**TINY, "train_freq": 1}),
              progress_bar=False)
    assert (run / "checkpoint" / "progress.json").read_text() == before  # nothing trained by a refused resume
    # --override: the run goes on with the new value, and says so
    cfg = dict(TINY, checkpoint_every=100)
    train(TrainConfig(run_dir=str(tmp_path / "o"), env_steps=200, **cfg), progress_bar=False)
    lines = []
    from modpilot.training.train import run_training

    run_training(TrainConfig(run_dir=str(tmp_path / "o"), env_steps=400, override=True,
                             **{**cfg, "sensor_mix": True}), log=lines.append)
    assert "--override: sensor_mix: False -> True" in lines
    assert json.loads((tmp_path / "o" / "config.json").read_text())["sensor_mix"] is True
    assert json.loads((tmp_path / "o" / "checkpoint" / "progress.json").read_text())["env_steps"] == 400


def test_transfer_initialises_from_a_module_and_contracts_are_checked(trained, tmp_path):
    _, source = trained
    cfg = TrainConfig(run_dir=str(tmp_path / "transfer"), env_steps=150, init_from=str(source),
                      **{**TINY, "missions": ["approach"]})
    module = train(cfg, command="test", progress_bar=False)
    contract = read_contract(module)
    assert contract.init_from == str(source) and contract.missions == ["approach"]
    with pytest.raises(ModuleError, match=r"missions: module \['approach'\], requested \['track'\]"):
        load_model(module, missions=["track"])
    contract.observation_version = 0
    with pytest.raises(ModuleError, match="observation layout: module v0"):
        check_contract(contract)


def test_corrupt_module_and_missing_module_are_clear_errors(tmp_path, trained):
    with pytest.raises(ModuleError, match="not a module"):
        load_model(tmp_path)
    _, module = trained
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "module.json").write_text((module / "module.json").read_text())
    (broken / "model.zip").write_bytes(b"not a zip")
    with pytest.raises(ModuleError, match="corrupt module model"):
        load_model(broken)


def test_corrupt_checkpoint_is_refused_and_left_untouched(tmp_path):
    run = tmp_path / "run"
    train(TrainConfig(run_dir=str(run), env_steps=300, **{**TINY, "learning_starts": 50}), progress_bar=False)
    model = run / "checkpoint" / "model.zip"
    model.write_bytes(b"garbage")
    csv_before = (run / "episodes.csv").read_bytes()
    with pytest.raises(ModuleError, match="corrupt checkpoint"):
        train(TrainConfig(run_dir=str(run), env_steps=600, **{**TINY, "learning_starts": 50}), progress_bar=False)
    assert model.read_bytes() == b"garbage"
    assert (run / "episodes.csv").read_bytes() == csv_before


def test_resume_refuses_a_changed_mission_file(tmp_path):
    text = open(load_mission("track").source).read()
    mission = tmp_path / "track.toml"
    mission.write_text(text)
    cfg = dict(TINY, missions=[str(mission)])
    train(TrainConfig(run_dir=str(tmp_path / "run"), env_steps=200, **cfg), progress_bar=False)
    mission.write_text(text.replace("close_weight_per_km = 5.0", "close_weight_per_km = 6.0"))
    with pytest.raises(ValueError, match="mission file.*changed"):
        train(TrainConfig(run_dir=str(tmp_path / "run"), env_steps=400, **cfg), progress_bar=False)


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_sigterm_stops_cleanly_with_a_checkpoint_and_a_module(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "modpilot", "train", "--mission", "track", "--run-dir", str(run),
                             "--env-steps", "1000000", "--net-arch", "16", "16", "--learning-starts", "100",
                             "--buffer-size", "2000", "--checkpoint-every", "1000000", "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (run / "episodes.csv").exists() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    progress = json.loads((run / "checkpoint" / "progress.json").read_text())
    assert 0 < progress["env_steps"] < 1_000_000
    assert read_contract(run / "module").env_steps == progress["env_steps"]


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_sac_over_n_envs_in_worker_processes_stores_every_envs_transitions_and_resumes(tmp_path):
    """--envs 3 --workers 2: SB3's SAC over training.vector; the replay buffer holds one column per env,
    each env's flights are logged, a worker's CPU counts, a resume continues the run."""
    run = tmp_path / "run"
    tiny = {**TINY, "curriculum": False, "envs": 3, "workers": 2, "missions": ["track-hold"], "reward": "task"}
    train(TrainConfig(run_dir=str(run), env_steps=1_500, **tiny), command="test", progress_bar=False)
    model = SAC.load(run / "checkpoint" / "model.zip", device="cpu")
    model.load_replay_buffer(run / "checkpoint" / "replay_buffer.pkl")
    buffer = model.replay_buffer
    assert buffer.n_envs == 3 and buffer.pos == 500  # 1,500 transitions: 500 vector steps of 3 envs
    firsts = buffer.observations[0, :, :]
    assert len({tuple(row) for row in firsts.round(6)}) == 3  # three flights, not one flown three times
    progress = json.loads((run / "checkpoint" / "progress.json").read_text())
    assert progress["env_steps"] == 1_500
    module = train(TrainConfig(run_dir=str(run), env_steps=2_100, **tiny), command="test", progress_bar=False)
    assert read_contract(module).env_steps == 2_100
    assert json.loads((run / "checkpoint" / "progress.json").read_text())["cpu_s"] > progress["cpu_s"]


@pytest.mark.parametrize("change, says", [
    (dict(curriculum=True), "give --no-curriculum"),
    (dict(curriculum=False, imitate="baseline/pursuit"), "--imitate fills a one-env replay buffer"),
    (dict(curriculum=False, envs=0), "expected a whole number of envs"),
    (dict(curriculum=False, workers=4), "workers=4: expected 1 to envs (3)"),
])
def test_sac_over_n_envs_refuses_what_cannot_work(tmp_path, change, says):
    cfg = TrainConfig(run_dir=str(tmp_path / "run"), env_steps=100, **{**TINY, "envs": 3, **change})
    with pytest.raises(ValueError, match=re.escape(says)):
        cfg.validate()
    assert not (tmp_path / "run").exists()


def test_dagger_refuses_envs_and_names_its_workers():
    cfg = TrainConfig(algo="dagger", missions=["track-hold"], envs=4, run_dir="/nonexistent")
    with pytest.raises(ValueError, match=re.escape("envs=4: DAgger flies whole flights") + ".*--workers N flies N"):
        cfg.validate()
