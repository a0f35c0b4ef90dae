"""Rollout workers as Ray actors on a local Ray cluster (`ray start --head` on 127.0.0.1): a PPO run with
its envs on two Ray actors flies the flights of two worker processes and ends with the same weights.
Each run is `modpilot train` in its own process, as a user runs it (Ray reads its loopback-only switch
when it is imported: the test's own process imported Ray before the switch was set)."""
import json
import subprocess
import sys

import pytest
import torch
from stable_baselines3 import PPO

from .test_sweep import ray_cluster  # noqa: F401 -- the fixture: a local cluster, loopback only

pytest.importorskip("ray", reason="the cluster extra: pip install -e '.[cluster]'")


def _train(run, *args):
    r = subprocess.run([sys.executable, "-m", "modpilot", "train", "--algo", "ppo", "--mission", "track-hold",
                        "--flight-mode", "stabilised", "--net-arch", "16", "--envs", "2", "--workers", "2",
                        "--env-steps", "256", "--ppo-n-steps", "64", "--ppo-batch-size", "64", "--ppo-n-epochs", "1",
                        "--eval-every", "0", "--no-progress", "--run-dir", str(run), *args],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return run / "module"


@pytest.mark.slow
def test_a_ppo_run_on_ray_actors_learns_what_it_learns_on_worker_processes(ray_cluster, tmp_path):  # noqa: F811
    on_ray = _train(tmp_path / "ray", "--worker-backend", "ray", "--ray-address", ray_cluster)
    here = _train(tmp_path / "local")
    a = PPO.load(on_ray / "model.zip", device="cpu").policy.state_dict()
    b = PPO.load(here / "model.zip", device="cpu").policy.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    config = json.loads((tmp_path / "ray" / "config.json").read_text())
    assert config["worker_backend"] == "ray" and config["ray_address"] == ray_cluster
