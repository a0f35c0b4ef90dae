"""Sweeps over seeds and dependent experiments: the local backend, and a real local Ray
cluster started by the test on 127.0.0.1 (with a worker killed mid-run)."""
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from modpilot.companion.missions import load_mission
from modpilot.training.sweep import LocalBackend, RunKey, Sweep, attempts

pytestmark = pytest.mark.slow
ray = pytest.importorskip("ray", reason="the cluster extra: pip install -e '.[cluster]'")

FIGURES = ("episodes", "min_score", "max_score", "mean_score", "score_successes", "condition_successes")


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """Two dependent experiments on a short tracking mission (episodes end after 40 steps),
    so that a few hundred env steps give real episodes and real statistics."""
    folder = tmp_path_factory.mktemp("plan")
    mission = folder / "short-track.toml"
    mission.write_text(Path(load_mission("track").source).read_text()
                       .replace("timeout_steps = 3000", "timeout_steps = 40"))
    assert "timeout_steps = 40" in mission.read_text()
    plan = folder / "plan.toml"
    common = 'net_arch = [32, 32]\nlearning_starts = 100\nbuffer_size = 5000\nbatch_size = 64\n'
    plan.write_text(
        f'[profiles.tiny]\ndescription = "tests"\ntrain_env_steps = 400\ncheckpoint_every = 100\n'
        f'eval_episodes = 2\nconnected_episodes = 2\n{common}\n'
        f'[profiles.long]\ndescription = "tests: long enough to be killed"\ntrain_env_steps = 2500\n'
        f'checkpoint_every = 200\neval_episodes = 2\nconnected_episodes = 2\n{common}\n'
        f'[experiments."1-1"]\nwhat = "scratch"\nkind = "train"\naircraft = "uav_type1"\n'
        f'missions = ["{mission}"]\npaper = {{ min = -1.0, max = 2.0, mean = 0.5, successes = 3 }}\n\n'
        f'[experiments."2-1"]\nwhat = "from 1-1"\nkind = "train"\naircraft = "uav_type1"\n'
        f'missions = ["{mission}"]\ninit_from = "1-1"\npaper = {{ min = -1.0, max = 2.0, mean = 0.5, successes = 3 }}\n')
    return str(plan)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory):
    """`ray start --head` on 127.0.0.1 with 2 CPUs and a token of its own; stopped at the end."""
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token",
           "RAY_AUTH_TOKEN": secrets.token_hex(16), "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    port = _free_port()
    temp = tmp_path_factory.mktemp("ray")
    ray_bin = shutil.which("ray", path=str(Path(sys.executable).parent))
    start = subprocess.run([ray_bin, "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port),
                            "--num-cpus", "2", "--include-dashboard", "false", "--disable-usage-stats",
                            "--temp-dir", str(temp)], env=env, capture_output=True, text=True, timeout=120)
    assert start.returncode == 0, start.stdout + start.stderr
    saved = {k: os.environ.get(k) for k in env if k.startswith("RAY_")}
    os.environ.update({k: v for k, v in env.items() if k.startswith("RAY_")})
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray_bin, "stop", "--force"], env=env, capture_output=True, timeout=120)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _figures(out: Path) -> dict:
    return {str(p.parent.relative_to(out)): {k: json.loads(p.read_text())[k] for k in FIGURES}
            for p in sorted(out.glob("*/seed-*/result.json"))}


def _modpilot(*args, env=None):
    return subprocess.run([sys.executable, "-m", "modpilot", "experiment", *args], capture_output=True, text=True,
                          timeout=900, env=env)


def test_ray_sweep_of_two_seeds_matches_the_local_backend(plan_file, ray_cluster, tmp_path):
    ray_out, local_out = tmp_path / "ray", tmp_path / "local"
    r = _modpilot("2-1", "--seeds", "2", "--profile", "tiny", "--plan", plan_file, "--out", str(ray_out),
                  "--backend", "ray", "--ray-address", ray_cluster)
    assert r.returncode == 0, r.stdout + r.stderr
    table = (ray_out / "tiny" / "results.md").read_text()
    assert "Seeds: 0, 1 (figures: mean ± standard deviation over seeds)" in table
    row = next(line for line in table.splitlines() if line.startswith("| 2-1 |"))
    assert row.count(" ± ") >= 5 and "-1.00 / 2.00 / 0.50" in row  # ours as mean ± std, the paper's beside
    ray_figures = _figures(ray_out / "tiny")
    assert sorted(ray_figures) == ["1-1/seed-0", "1-1/seed-1", "2-1/seed-0", "2-1/seed-1"]
    assert all(f["episodes"] >= 5 for f in ray_figures.values())  # real episodes, real statistics
    contract = json.loads((ray_out / "tiny" / "2-1" / "seed-1" / "run" / "module" / "module.json").read_text())
    assert contract["init_from"].endswith("1-1/seed-1/run/module")  # the same seed's 1-1
    assert (ray_out / "tiny" / "2-1" / "scores.png").stat().st_size > 10_000  # the spread over seeds

    r = _modpilot("2-1", "--seeds", "2", "--profile", "tiny", "--plan", plan_file, "--out", str(local_out),
                  "--backend", "local", "--workers", "2")
    assert r.returncode == 0, r.stdout + r.stderr
    assert _figures(local_out / "tiny") == ray_figures  # same seeds, same numbers, whichever backend
    table_local = (local_out / "tiny" / "results.md").read_text()
    strip = lambda t: [line.split(" | ")[3:] for line in t.splitlines() if line.startswith("| 2-1")]  # noqa: E731
    assert strip(table_local) == strip(table)

    # a sweep run again redoes nothing
    stamp = (local_out / "tiny" / "1-1" / "seed-0" / "result.json").stat().st_mtime_ns
    r = _modpilot("2-1", "--seeds", "2", "--profile", "tiny", "--plan", plan_file, "--out", str(local_out))
    assert r.returncode == 0 and "4 of 4 runs already done" in r.stdout
    assert (local_out / "tiny" / "1-1" / "seed-0" / "result.json").stat().st_mtime_ns == stamp


def _task_pids(out: Path | None = None) -> list[int]:
    """Ray worker processes running a task; those holding a file open under ``out`` (a run in
    progress: its logs) first -- a worker between tasks keeps its title for a moment."""
    pids, busy = [], []
    for pid in os.listdir("/proc"):
        try:
            if pid.isdigit() and Path(f"/proc/{pid}/cmdline").read_bytes().startswith(b"ray::_task"):
                pids.append(int(pid))
                if out is not None and any(os.readlink(fd).startswith(str(out))
                                           for fd in Path(f"/proc/{pid}/fd").iterdir()):
                    busy.append(int(pid))
        except OSError:
            pass
    return busy + [p for p in pids if p not in busy]


def test_a_ray_worker_killed_mid_run_is_retried_and_the_sweep_completes(plan_file, ray_cluster, tmp_path):
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "modpilot", "experiment", "2-1", "--seeds", "2", "--profile",
                             "long", "--plan", plan_file, "--out", str(out), "--backend", "ray", "--ray-address",
                             ray_cluster], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    checkpoint = out / "long" / "1-1" / "seed-0" / "run" / "checkpoint" / "progress.json"
    deadline = time.time() + 300
    while not checkpoint.exists() and time.time() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    assert checkpoint.exists(), "1-1 seed 0 never checkpointed"
    killed = None
    for pid in _task_pids(out):  # a Ray worker busy with a run (1-1 of seed 0 or 1): it dies mid-run
        try:
            os.kill(pid, signal.SIGKILL)
            killed = pid
            break
        except ProcessLookupError:
            continue
    assert killed is not None, "no Ray task process to kill"
    out_text, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, out_text + err
    results = sorted((out / "long").glob("*/seed-*/result.json"))
    assert len(results) == 4
    retried = [k for k in (RunKey("1-1", 0), RunKey("1-1", 1)) if attempts(out / "long", k) >= 2]
    assert retried, "the killed run was not started again"
    for key in retried:  # resumed from its checkpoint: the env steps of the finished run are the budget's
        result = json.loads((out / "long" / key.id / f"seed-{key.seed}" / "run" / "module" / "module.json")
                            .read_text())
        assert result["env_steps"] == 2500


def test_local_backend_retries_a_killed_worker(plan_file, tmp_path):
    sweep = Sweep(["1-1"], seeds=[3], profile="long", out=tmp_path, plan_file=plan_file, log=lambda *_: None)
    backend = LocalBackend(workers=1, retries=2, log=lambda *_: None)
    key = RunKey("1-1", 3)
    backend.submit(sweep.spec(key))
    checkpoint = tmp_path / "1-1" / "seed-3" / "run" / "checkpoint" / "progress.json"
    deadline = time.time() + 300
    while not checkpoint.exists() and time.time() < deadline:
        time.sleep(0.1)
    backend.running[key][0].send_signal(signal.SIGKILL)  # the worker dies mid-run
    finished = []
    while not finished and time.time() < deadline + 300:
        finished = backend.wait(1.0)
    backend.shutdown()
    assert finished and finished[0][0] == key and attempts(tmp_path, key) == 2
    module = json.loads((tmp_path / "1-1" / "seed-3" / "run" / "module" / "module.json").read_text())
    assert module["env_steps"] == 2500  # resumed from the checkpoint to the budget, not started over
    log = (tmp_path / "1-1" / "seed-3" / "worker.log").read_text()
    assert "from its checkpoint: " in log and "from its checkpoint: 0 env steps" not in log
