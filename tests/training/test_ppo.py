"""--algo ppo: SB3's PPO over N envs, resumed exactly (the same weights as a run never stopped), a dead
worker said in one line and resumed from, bad options refused before anything is written."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from stable_baselines3 import PPO

from modpilot.companion.actor import Actor
from modpilot.training.config import PpoSettings, TrainConfig
from modpilot.training.train import run_training

SMALL = dict(algo="ppo", missions=["track-hold"], scenario="track-any", flight_mode="stabilised", curriculum=False,
             reward="task", net_arch=[32, 32], ppo=PpoSettings(n_steps=128, batch_size=64, n_epochs=2))


def _run(run: Path, steps: int, workers: int = 1):
    cfg = TrainConfig(**SMALL, envs=2, workers=workers, env_steps=steps, run_dir=str(run))
    return run_training(cfg, "test", log=lambda _line: None)


def _weights(folder: Path) -> dict:
    return PPO.load(folder / "model.zip", device="cpu").policy.state_dict()


@pytest.mark.slow
def test_a_resumed_run_ends_with_the_weights_of_a_run_never_stopped(tmp_path):
    whole = _run(tmp_path / "whole", 1536)
    _run(tmp_path / "cut", 512, workers=2)  # stopped after two rollouts, in two worker processes
    resumed = _run(tmp_path / "cut", 1536)  # resumed: each env's flight replayed, the generators restored
    assert whole.spent.env_steps == resumed.spent.env_steps == 1536 and resumed.session.env_steps == 1024
    a, b = _weights(whole.module), _weights(resumed.module)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    fresh = _weights(tmp_path / "cut" / "checkpoint")  # the checkpoint moved with the run
    assert all(torch.equal(a[k], fresh[k]) for k in a)
    contract = json.loads((whole.module / "module.json").read_text())
    assert contract["algo"] == "ppo" and contract["flight_mode"] == "stabilised" and contract["kind"] == "sac"
    assert contract["hyperparameters"]["envs"] == 2 and contract["hyperparameters"]["ppo"]["n_steps"] == 128
    # the shipped actor (actor.pt) flies as PPO's own deterministic predict
    model, actor = PPO.load(whole.module / "model.zip", device="cpu"), Actor(whole.module / "actor.pt")
    obs = torch.linspace(-2, 2, 100).numpy()
    assert abs(model.predict(obs, deterministic=True)[0] - actor.act(obs)).max() < 1e-6


def _train(run: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "modpilot", "train", "--algo", "ppo", "--mission", "track-hold",
                             "--flight-mode", "stabilised", "--net-arch", "16", "--ppo-n-steps", "64",
                             "--ppo-batch-size", "64", "--ppo-n-epochs", "1", "--eval-every", "0", "--no-progress",
                             "--run-dir", str(run),
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _grandchildren(pid: int) -> list[int]:
    """The worker processes: children of the forkserver, a child of the run's process."""
    found = []
    for child in Path(f"/proc/{pid}/task/{pid}/children").read_text().split():
        found += [int(g) for g in Path(f"/proc/{child}/task/{child}/children").read_text().split()]
    return found


@pytest.mark.slow
def test_a_dead_worker_stops_the_run_in_one_line_and_the_same_command_resumes_it(tmp_path):
    run = tmp_path / "run"
    args = ("--envs", "2", "--workers", "2", "--env-steps", "4000")
    process = _train(run, *args)
    deadline = time.monotonic() + 120
    while not (run / "checkpoint" / "progress.json").exists():  # a checkpoint to come back to
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.2)
    workers = _grandchildren(process.pid)
    assert len(workers) == 1, workers  # worker 1; worker 0 is the run's own process
    os.kill(workers[0], signal.SIGKILL)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 2, out + err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "rollout worker" in errors[0] and "exit code -9" in errors[0], err
    assert "run the same command to resume" in errors[0] and "Traceback" not in err
    saved = json.loads((run / "checkpoint" / "progress.json").read_text())["env_steps"]
    assert 0 < saved < 4000
    process = _train(run, *args)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, out + err
    assert f"resuming {run} from its checkpoint: {saved} env steps" in err
    assert "stopped: --env-steps 4000 flown" in out


@pytest.mark.parametrize("args, says", [
    (("--envs", "0"), "envs=0: expected a whole number of envs >= 1"),
    (("--envs", "99"), "envs=99: more than 8 per core"),
    (("--envs", "2", "--workers", "3"), "workers=3: expected 1 to envs (2) processes"),
    (("--envs", "4", "--ppo-batch-size", "512"), "ppo.batch_size=512: more than a rollout's 256"),
    (("--scenario", "track-anyy"), "track-anyy"),
])
def test_bad_options_are_one_line_and_leave_no_folder(tmp_path, args, says):
    run = tmp_path / "run"
    process = _train(run, *args)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 2, out + err
    assert says in err and "Traceback" not in err
    assert not run.exists()


def test_envs_of_sac_need_the_curriculum_off():
    with pytest.raises(ValueError, match="envs=2: N envs at once train without Algorithm 2's curriculum"):
        TrainConfig(algo="sac", envs=2, run_dir="/nonexistent").validate()
