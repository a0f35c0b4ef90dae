"""Sweeps: every (experiment, seed) run of a plan, on worker processes or on Ray.

``Sweep(["1-1", "2-1"], seeds=[0, 1], profile="smoke", out=DIR).run(backend)`` runs each
experiment with each seed, and before a run what it depends on *with the same seed* (2-1
of seed 1 starts from 1-1 of seed 1's weights; 3-x need 1-1 and 2-1; 4-x need 3-x's
modules). Runs whose dependencies are done are handed to the backend as soon as a worker
is free; a finished run (``result.json``) is never redone, so an interrupted sweep resumes
where it stopped. A run whose worker dies is retried (up to ``retries`` times); training
resumes from the run's last checkpoint (``modpilot train``'s own resume).

Backends:

* ``LocalBackend(workers)``: each run is a child process ``python -m modpilot.training.sweep``,
  ``workers`` at a time (two on a 2-core machine), one torch thread each, in a session of its
  own: Ctrl-C reaches the sweep alone, which stops its workers (SIGTERM: a training run writes
  its checkpoint and exits; killed after ``STOP_GRACE_S``). An interrupted run writes no
  ``result.json``: the next sweep resumes it.
* ``training.ray_backend.RayBackend``: each run is a Ray task with the CPUs it needs; Ray
  retries tasks whose worker died. The only module that imports Ray.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .experiments import ExperimentError, Result, RunInterrupted, load_plan, order, run_dependencies, run_folder, \
    run_one, write_report
from .modules import ModuleError

ATTEMPTS_FILE = "attempts.txt"  # in the run folder: one line per start of the run


@dataclass(frozen=True)
class RunKey:
    id: str
    seed: int

    def __str__(self) -> str:
        return f"{self.id}/seed-{self.seed}"


@dataclass
class RunSpec:
    """Everything a worker needs to run one (experiment, seed) -- plain data, picklable."""

    id: str
    seed: int
    profile: str
    out: str
    plan_file: str | None = None
    plan: dict = field(default_factory=dict)
    torch_threads: int = 1

    @property
    def key(self) -> RunKey:
        return RunKey(self.id, self.seed)


def execute(spec: RunSpec) -> dict:
    """Run one spec in this process (what every backend's worker calls); returns the Result."""
    import torch

    torch.set_num_threads(spec.torch_threads)
    folder = run_folder(Path(spec.out), spec.id, spec.seed)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ATTEMPTS_FILE, "a") as f:
        f.write(f"{time.time():.3f} pid {os.getpid()}\n")
    plan = spec.plan or load_plan(*([spec.plan_file] if spec.plan_file else []))
    return asdict(run_one(spec.id, spec.seed, spec.profile, spec.out, plan, progress=False))


def attempts(out: str | Path, key: RunKey) -> int:
    path = run_folder(Path(out), key.id, key.seed) / ATTEMPTS_FILE
    return len(path.read_text().splitlines()) if path.exists() else 0


class RunFailed(RuntimeError):
    """A run failed for good (its retries used up)."""


class LocalBackend:
    """Runs as child processes on the local machine, ``workers`` at a time."""

    name = "local"

    def __init__(self, workers: int = 2, retries: int = 2, log=print):
        if workers < 1:
            raise ValueError(f"workers={workers!r}: expected >= 1")
        self.workers, self.retries, self.log = workers, retries, log
        self.running: dict[RunKey, tuple[subprocess.Popen, RunSpec, int]] = {}

    @property
    def free(self) -> int:
        return self.workers - len(self.running)

    def submit(self, spec: RunSpec, tries: int = 0) -> None:
        folder = run_folder(Path(spec.out), spec.id, spec.seed)
        folder.mkdir(parents=True, exist_ok=True)
        log = open(folder / "worker.log", "a")
        args = [sys.executable, "-m", "modpilot.training.sweep", "--id", spec.id, "--seed", str(spec.seed),
                "--profile", spec.profile, "--out", spec.out, "--torch-threads", str(spec.torch_threads)]
        if spec.plan_file:
            args += ["--plan", spec.plan_file]
        env = {**os.environ, "JSBSIM_DEBUG": "0", "OMP_NUM_THREADS": str(spec.torch_threads)}
        proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                start_new_session=True)  # our Ctrl-C is not theirs: shutdown() stops them
        log.close()
        self.running[spec.key] = (proc, spec, tries)

    def wait(self, timeout_s: float = 0.5) -> list[tuple[RunKey, dict]]:
        """Runs that finished since the last call; dead workers are resubmitted."""
        deadline = time.monotonic() + timeout_s
        finished = []
        while not finished and time.monotonic() < deadline:
            for key, (proc, spec, tries) in list(self.running.items()):
                code = proc.poll()
                if code is None:
                    continue
                del self.running[key]
                done = run_folder(Path(spec.out), spec.id, spec.seed) / "result.json"
                if code == 0 and done.exists():
                    finished.append((key, json.loads(done.read_text())))
                elif code == CONFIG_ERROR_EXIT:
                    raise RunFailed(f"run {key}: {_last_error(run_folder(Path(spec.out), spec.id, spec.seed))}")
                elif tries < self.retries:
                    self.log(f"run {key}: worker exited {code}; retrying from its last checkpoint "
                             f"(retry {tries + 1} of {self.retries})")
                    self.submit(spec, tries + 1)
                else:
                    raise RunFailed(f"run {key} failed {tries + 1} times (last exit {code}); see "
                                    f"{run_folder(Path(spec.out), spec.id, spec.seed) / 'worker.log'}")
            if not finished:
                time.sleep(0.05)
        return finished

    def shutdown(self) -> None:
        """Stop the workers still running: SIGTERM (a training writes its checkpoint), SIGKILL after
        ``STOP_GRACE_S``; a second Ctrl-C meanwhile cannot leave one behind."""
        previous = ignore_sigint()
        try:
            procs = [proc for proc, _, _ in self.running.values()]
            for proc in procs:
                if proc.poll() is None:
                    proc.terminate()
                    proc.send_signal(signal.SIGCONT)  # a stopped worker (Ctrl-Z) handles its SIGTERM now
            deadline = time.monotonic() + STOP_GRACE_S
            for proc in procs:
                try:
                    proc.wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            self.running.clear()
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)


def ignore_sigint():
    """SIG_IGN for SIGINT; the handler it replaces (None off the main thread, where signals cannot be set)."""
    try:
        return signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:
        return None


STOP_GRACE_S = 10.0  # a stopped worker's time to write its checkpoint before it is killed
CONFIG_ERROR_EXIT = 2  # a worker's configuration error (ExperimentError, ModuleError): reported once, not retried


def _last_error(folder: Path) -> str:
    """The worker's own words for a configuration error (its log's last 'error:' line)."""
    try:
        lines = (folder / "worker.log").read_text().splitlines()
    except OSError:
        return "a configuration error (no worker.log)"
    errors = [ln[len("error: "):] for ln in lines if ln.startswith("error: ")]
    return errors[-1] if errors else (lines[-1] if lines else "a configuration error")


class Sweep:
    def __init__(self, ids: list[str], seeds: list[int], profile: str = "smoke",
                 out: str | Path = "~/modpilot-runs/experiments", plan_file: str | None = None,
                 torch_threads: int = 1, log=print):
        if not seeds:
            raise ValueError("a sweep needs at least one seed")
        self.plan_file = plan_file
        self.plan = load_plan(plan_file) if plan_file else load_plan()
        if profile not in self.plan["profiles"]:
            raise ExperimentError(f"unknown profile {profile!r}: expected one of {sorted(self.plan['profiles'])}")
        self.profile, self.seeds = profile, list(seeds)
        self.out = Path(out).expanduser()
        self.ids = order(ids, self.plan)
        self.torch_threads = torch_threads
        self.log = log
        self.runs = [RunKey(i, s) for s in self.seeds for i in self.ids]

    def spec(self, key: RunKey) -> RunSpec:
        return RunSpec(key.id, key.seed, self.profile, str(self.out), self.plan_file, self.plan, self.torch_threads)

    def deps(self, key: RunKey) -> list[RunKey]:
        return [RunKey(d, key.seed) for d in run_dependencies(key.id, self.plan)]

    def run(self, backend) -> list[Result]:
        results: dict[RunKey, dict] = {}
        for key in self.runs:  # finished before: reuse (a sweep resumes without redoing)
            done = run_folder(self.out, key.id, key.seed) / "result.json"
            if done.exists():
                results[key] = json.loads(done.read_text())
        pending = [k for k in self.runs if k not in results]
        if results:
            self.log(f"{len(results)} of {len(self.runs)} runs already done in {self.out}: reused")
        started = time.monotonic()
        submitted: set[RunKey] = set()
        try:
            while len(results) < len(self.runs):
                for key in pending:
                    if key in submitted or backend.free <= 0:
                        continue
                    if all(d in results for d in self.deps(key)):
                        backend.submit(self.spec(key))
                        submitted.add(key)
                        self.log(f"run {key}: started on {backend.name}")
                for key, result in backend.wait():
                    results[key] = result
                    self.log(f"run {key}: done ({len(results)} of {len(self.runs)}, "
                             f"{time.monotonic() - started:.0f} s)")
        finally:
            backend.shutdown()
        ordered = [Result(**results[k]) for k in sorted(self.runs, key=lambda k: (self.ids.index(k.id), k.seed))]
        write_report(ordered, self.out, self.profile, self.plan["profiles"][self.profile])
        return ordered


def main(argv: list[str] | None = None) -> int:
    """A local worker: run one (experiment, seed) and exit 0 when its result.json is written."""
    p = argparse.ArgumentParser(prog="python -m modpilot.training.sweep", description=main.__doc__)
    p.add_argument("--id", required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--profile", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--plan")
    p.add_argument("--torch-threads", type=int, default=1)
    a = p.parse_args(argv)
    try:
        execute(RunSpec(a.id, a.seed, a.profile, a.out, a.plan, torch_threads=a.torch_threads))
    except (ExperimentError, ModuleError) as exc:  # a configuration error: retrying cannot help
        print(f"error: {exc}", file=sys.stderr)
        return CONFIG_ERROR_EXIT
    except (RunInterrupted, KeyboardInterrupt) as exc:  # stopped by the sweep (or by hand): no result.json
        print(f"interrupted: {exc or 'Ctrl-C'}", file=sys.stderr)
        import gc

        gc.freeze()  # the exit need not collect torch's objects one by one: the sweep waits for it
        return INTERRUPTED_EXIT
    return 0


INTERRUPTED_EXIT = 130


if __name__ == "__main__":
    sys.exit(main())
