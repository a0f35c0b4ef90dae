"""Ctrl-C on the long commands (issue 25): `eval`, `suite`, `train`, `experiment` (a sweep, local and
on Ray) stop within seconds with one line, ``interrupted: ...``, and exit 130 -- no traceback, no
worker left running -- whether the whole process group gets SIGINT (a terminal's Ctrl-C) or only the
command's own process (``kill -INT``).

Real commands in real processes: each is started, left to begin its work (its first progress line,
its first checkpoint), then sent SIGINT; its process tree is taken just before.
"""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from modpilot.companion.missions import load_mission

# the goal is 2 s; the slack is for a CI machine whose two cores are shared with other tests
STOPS_WITHIN_S = 3.0
RAY_STOPS_WITHIN_S = 6.0  # ray.shutdown() stops its raylet and GCS gracefully (about 2 s on two busy cores)
PROGRESS = re.compile(r": \d+/\d+ flights|^training: \d+% of the budget|^evaluation \d+ at |^\d\d:\d\d:\d\d ")


class Command:
    """``python -m modpilot ARGS`` in a session of its own (so that its whole group can be signalled),
    its stdout and stderr read line by line as they come."""

    started: list["Command"] = []  # this test's commands, killed with their trees when it ends (kill_left_over)

    def __init__(self, *args: str):
        self.proc = subprocess.Popen([sys.executable, "-m", "modpilot", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, start_new_session=True,
                                     env={**os.environ, "JSBSIM_DEBUG": "0"})
        self.lines: list[str] = []
        self.readers = [threading.Thread(target=self._read, args=(f,), daemon=True)
                        for f in (self.proc.stdout, self.proc.stderr)]
        for reader in self.readers:
            reader.start()
        self.seen: set[int] = set()  # every process seen below it while waiting (a worker outlives its parent)
        Command.started.append(self)

    def kill_tree(self) -> None:
        """SIGKILL to the command's group and to every process seen below it that is still ours (a worker in a
        session of its own, or one left behind by a parent that has gone)."""
        below = self.seen | set(descendants(self.proc.pid))
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        for pid in below:
            if "modpilot" in _cmdline(pid) or "ray" in _cmdline(pid):  # not a pid the system has reused since
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        self.proc.wait(10)

    def _read(self, stream) -> None:
        for line in stream:
            self.lines.append(line.rstrip("\n"))

    def wait_until(self, started, timeout_s: float = 240.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not started():
            self.seen.update(descendants(self.proc.pid))
            assert self.proc.poll() is None, "ended before it was interrupted:\n" + "\n".join(self.lines)
            assert time.monotonic() < deadline, "never started its work:\n" + "\n".join(self.lines)
            time.sleep(0.1)

    def interrupt(self, whole_group: bool) -> tuple[float, list[str], list[int]]:
        """SIGINT; the seconds until it exited, the lines said after the signal, its descendants before."""
        tree = descendants(self.proc.pid)
        self.seen.update(tree)
        said = len(self.lines)
        sent = time.monotonic()
        if whole_group:
            os.killpg(self.proc.pid, signal.SIGINT)
        else:
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(60)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
        elapsed = time.monotonic() - sent
        for reader in self.readers:
            reader.join(10)
        return elapsed, self.lines[said:], tree

    def said(self, text: str) -> bool:
        return any(text in line for line in self.lines)


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children, theirs, ...), from /proc."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parents[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = [], [pid]
    while frontier:
        below = [child for child, parent in parents.items() if parent in frontier]
        found += below
        frontier = below
    return found


def running(pids: list[int]) -> list[str]:
    """Those of ``pids`` still running (a zombie has exited), with their command lines."""
    alive = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if state != "Z":
            alive.append(f"{pid}: {cmd}")
    return alive


def assert_stopped_cleanly(command: Command, elapsed: float, after: list[str], tree: list[int],
                           within_s: float = STOPS_WITHIN_S) -> None:
    everything = "\n".join(command.lines)
    assert command.proc.returncode == 130, everything
    assert "Traceback" not in everything and "KeyboardInterrupt" not in everything, everything
    said = [line for line in after if line.strip() and not PROGRESS.search(line)]
    assert len(said) == 1 and said[0].startswith("interrupted: "), everything  # one line, and only it
    assert elapsed < within_s, f"took {elapsed:.1f} s to stop"
    time.sleep(0.2)  # a worker killed at the end is reaped by now
    assert running(tree) == [], f"left running: {running(tree)}"


@pytest.fixture(autouse=True)
def kill_left_over():
    """A test that fails before its command has stopped leaves nothing running behind it."""
    yield
    while Command.started:
        Command.started.pop().kill_tree()


BOTH_WAYS = pytest.mark.parametrize("whole_group", [True, False], ids=["group", "parent-only"])


@BOTH_WAYS
@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_ctrl_c_stops_eval_with_one_line(whole_group):
    command = Command("eval", "baseline/pursuit-track", "--episodes", "60")
    command.wait_until(lambda: command.said("flights"))  # piped: a line per 5 % of the flights
    assert_stopped_cleanly(command, *command.interrupt(whole_group))


@pytest.mark.slow
@BOTH_WAYS
def test_ctrl_c_stops_a_suite_and_its_worker_processes(whole_group):
    command = Command("suite", "--baseline", "pursuit", "--only", "track: straight", "--episodes", "60",
                      "--workers", "2")
    command.wait_until(lambda: command.said("flights"))
    workers = [p for p in descendants(command.proc.pid) if "multiprocessing" in _cmdline(p)]
    assert len(workers) >= 2, "no worker processes to stop"
    assert_stopped_cleanly(command, *command.interrupt(whole_group))


@pytest.mark.slow
@BOTH_WAYS
def test_ctrl_c_stops_training_mid_evaluation_with_a_checkpoint_and_one_line(tmp_path, whole_group):
    run = tmp_path / "run"
    command = Command("train", "--mission", "track-hold", "--run-dir", str(run), "--env-steps", "100000",
                      "--eval-every", "300", "--eval-episodes", "4", "--net-arch", "16", "16",
                      "--learning-starts", "100", "--buffer-size", "2000")
    command.wait_until(lambda: command.said("evaluation 2 at "))  # its second evaluation is flying
    assert_stopped_cleanly(command, *command.interrupt(whole_group))
    assert command.lines[-1].startswith("interrupted: ") and "run the same command to resume" in command.lines[-1]
    progress = json.loads((run / "checkpoint" / "progress.json").read_text())
    assert json.loads((run / "module" / "module.json").read_text())["env_steps"] == progress["env_steps"]
    rows = (run / "evaluations.csv").read_text().splitlines()
    assert len(rows) == 2  # the header and evaluation 1: the one in flight is dropped, not half-written


@pytest.mark.slow
def test_ctrl_c_stops_a_dagger_run_with_one_line_and_its_last_whole_iteration(tmp_path):
    run = tmp_path / "run"
    command = Command("train", "--algo", "dagger", "--mission", "track-hold", "--run-dir", str(run),
                      "--env-steps", "1000000", "--dagger-episodes", "2", "--dagger-gradient-steps", "50",
                      "--eval-every", "1000000", "--eval-episodes", "2", "--net-arch", "16", "16")
    command.wait_until(lambda: command.said("iteration 1:"))  # one whole iteration, the second in flight
    assert_stopped_cleanly(command, *command.interrupt(True))
    assert "iteration 2 dropped" in command.lines[-1] and "run the same command to resume" in command.lines[-1]
    state = json.loads((run / "checkpoint" / "state.json").read_text())
    assert state["iteration"] == 1 and json.loads((run / "module" / "module.json").read_text())["kind"] == "learned"


@pytest.mark.slow
@BOTH_WAYS
def test_ctrl_c_stops_a_dagger_run_and_its_flying_workers(tmp_path, whole_group):
    run = tmp_path / "run"
    command = Command("train", "--algo", "dagger", "--mission", "track-hold", "--run-dir", str(run),
                      "--env-steps", "1000000", "--dagger-episodes", "4", "--dagger-gradient-steps", "50",
                      "--eval-every", "1000000", "--eval-episodes", "2", "--net-arch", "16", "16", "--workers", "2")
    command.wait_until(lambda: command.said("iteration 1:"))
    command.wait_until(lambda: len(descendants(command.proc.pid)) >= 2)  # iteration 2's flights, in the workers
    assert_stopped_cleanly(command, *command.interrupt(whole_group))
    assert "iteration 2 dropped" in command.lines[-1]
    assert json.loads((run / "checkpoint" / "state.json").read_text())["iteration"] == 1


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """One experiment, a short tracking mission (episodes of 40 steps), a budget far beyond the test."""
    folder = tmp_path_factory.mktemp("plan")
    mission = folder / "short-track.toml"
    mission.write_text(Path(load_mission("track").source).read_text()
                       .replace("timeout_steps = 3000", "timeout_steps = 40"))
    plan = folder / "plan.toml"
    plan.write_text(
        '[profiles.long]\ndescription = "tests: long enough to be interrupted"\ntrain_env_steps = 1000000\n'
        'checkpoint_every = 200\neval_episodes = 2\nconnected_episodes = 2\nnet_arch = [32, 32]\n'
        'learning_starts = 100\nbuffer_size = 5000\nbatch_size = 64\n\n'
        f'[experiments."1-1"]\nwhat = "scratch"\nkind = "train"\naircraft = "uav_type1"\nmissions = ["{mission}"]\n'
        'paper = { min = -1.0, max = 2.0, mean = 0.5, successes = 3 }\n')
    return str(plan)


def _sweep(plan_file: str, out: Path, *backend: str) -> Command:
    command = Command("experiment", "1-1", "--seeds", "2", "--profile", "long", "--plan", plan_file, "--out",
                      str(out), *backend)
    checkpoints = lambda: len(list(out.glob("long/1-1/seed-*/run/checkpoint/progress.json"))) == 2  # noqa: E731
    command.wait_until(checkpoints)  # both runs are training
    return command


@pytest.mark.slow
@BOTH_WAYS
def test_ctrl_c_stops_a_local_sweep_and_its_workers_without_a_result(plan_file, tmp_path, whole_group):
    out = tmp_path / "sweep"
    command = _sweep(plan_file, out)
    assert_stopped_cleanly(command, *command.interrupt(whole_group))
    assert not list(out.glob("long/*/seed-*/result.json"))  # an interrupted run is not a finished one
    log = (out / "long" / "1-1" / "seed-0" / "worker.log").read_text()
    assert "interrupted: run 1-1 seed 0 stopped by SIGTERM" in log  # the worker wrote its checkpoint and went


@pytest.mark.slow
@BOTH_WAYS
def test_ctrl_c_stops_a_ray_sweep_and_its_private_cluster(plan_file, tmp_path, whole_group):
    pytest.importorskip("ray", reason="the cluster extra: pip install -e '.[cluster]'")
    out = tmp_path / "sweep"
    command = _sweep(plan_file, out, "--backend", "ray")
    assert_stopped_cleanly(command, *command.interrupt(whole_group), within_s=RAY_STOPS_WITHIN_S)
    assert not list(out.glob("long/*/seed-*/result.json"))


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""
