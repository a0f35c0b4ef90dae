"""Fly a suite (``training.suite``) with one pilot set, in one or more worker processes.

A pilot set is what ``modpilot suite`` was given: module folders (a module, or a chain
and its modules), a graph's modules, or a baseline by name (``pursuit``: the classical
guidance modules of ``modules/baseline``; ``hands-off``: neutral stick at trim
throttle). Work is split by episode; each episode builds its own env from its seed, so
the table is the same for any number of workers.

Ctrl-C is the parent's alone: the workers start with SIGINT ignored (no traceback of theirs),
and whatever ends a suite early -- Ctrl-C to the parent or to the whole process group, an
error -- stops them at once (``worker_pool``) instead of letting them fly what is queued.
"""
from __future__ import annotations

import multiprocessing
import signal
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Sequence

from modpilot.companion.policy import load_pilot
from modpilot.modules import MODULES_DIR

from .env import MissionEnv
from .evaluate import default_aircraft, fly_episode, json_safe, phase_pilots, pilot_kinds
from .modules import ModuleError
from .suite import Condition, Progress, Suite, condition_aircraft, overall, seeds_of, summarise

BASELINE_DIR = MODULES_DIR / "baseline"
BASELINES = ("pursuit", "hands-off")


@dataclass(frozen=True)
class PilotSet:
    """What flies: module folders in chain order, or a baseline by name."""

    modules: tuple[str, ...] = ()
    baseline: str | None = None
    aircraft: str | None = None  # fly on this UAV (default: the modules' own; baselines: uav_type1)

    def __post_init__(self) -> None:
        if bool(self.modules) == bool(self.baseline):
            raise ModuleError("a suite flies module folders or one baseline, not both and not neither")
        if self.baseline is not None and self.baseline not in BASELINES:
            raise ModuleError(f"unknown baseline {self.baseline!r}: expected one of {BASELINES}")

    @property
    def label(self) -> str:
        if self.baseline:
            return self.baseline
        return " -> ".join(Path(m).name if Path(m).name != "module" else Path(m).parent.name for m in self.modules)


_CACHE: dict = {}


def _module_pilots(pilot_set: PilotSet) -> list:
    key = ("modules", pilot_set.modules)
    if key not in _CACHE:
        _CACHE[key] = [load_pilot(m) for m in pilot_set.modules]
    return _CACHE[key]


def pilots_for(pilot_set: PilotSet, condition: Condition) -> list | None:
    """The pilots (one per mission, or one for all) that fly ``condition``, or None if none can."""
    kinds = list(condition.kinds)
    if pilot_set.baseline == "pursuit":
        return [load_pilot(BASELINE_DIR / f"pursuit-{k}") for k in kinds]
    if pilot_set.baseline == "hands-off":
        from modpilot.companion.guidance import HandsOff

        return [HandsOff() for _ in kinds]
    pilots = _module_pilots(pilot_set)
    if [k for p in pilots for k in pilot_kinds(p.contract)] == kinds:
        return pilots
    if len(kinds) == 1:
        for p in pilots:
            if pilot_kinds(p.contract) == kinds:
                return [p]
    return None


def pilot_aircraft(pilot_set: PilotSet) -> str:
    if pilot_set.aircraft:
        return pilot_set.aircraft
    if pilot_set.baseline:
        return "uav_type1"
    return default_aircraft(_module_pilots(pilot_set))


def _fly(pilot_set: PilotSet, suite: Suite, index: int, episode: int, seed: int) -> tuple[int, dict]:
    condition = suite.conditions[index]
    pilots = pilots_for(pilot_set, condition)
    key = ("scenario", suite.source, index)
    if key not in _CACHE:
        _CACHE[key] = condition.build_scenario(f"{suite.source}: {condition.name}")
    env = MissionEnv(condition_aircraft(condition, pilot_aircraft(pilot_set)), list(condition.missions),
                     reward="task", scenario=_CACHE[key], sensor=condition.telemetry, noise_scale=condition.noise,
                     alt_offset_ft=condition.alt_offset_ft, after_success_s=suite.after_success_s,
                     reference="mission" if len({id(p) for p in pilots}) > 1 else "flight")
    per_phase = phase_pilots(pilots, env.missions)
    row = {"condition": condition.name, "episode": episode, **fly_episode(env, per_phase, seed)}
    env.close()
    return index, row


def _init_worker() -> None:
    import torch

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # inherited already (submit_all); here for a worker spawned later
    torch.set_num_threads(1)


STOP_GRACE_S = 1.0  # a terminated worker's time to exit before it is killed


@contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` spawned processes (fresh interpreters: no inherited torch/JSBSim state)
    that leaves Ctrl-C to this process and does not outlive a block that ends early: its workers are
    cancelled, terminated and, after ``STOP_GRACE_S``, killed. Submit with :func:`submit_all`."""
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init_worker)
    try:
        yield pool
    except BaseException:
        stop_workers(pool)
        raise
    pool.shutdown(wait=True)


def submit_all(pool: ProcessPoolExecutor, fn: Callable, calls: Sequence[tuple]) -> list:
    """``pool.submit(fn, *args)`` for each ``args``, with SIGINT ignored meanwhile: the workers spawned
    by these submits inherit the ignore from their first instruction on, so a Ctrl-C to the whole
    process group reaches only this process (which stops them)."""
    with _sigint_ignored():
        return [pool.submit(fn, *args) for args in calls]


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel what is queued and end the workers now, a second Ctrl-C notwithstanding."""
    with _sigint_ignored():
        # the workers' handles: ProcessPoolExecutor has no public one before Python 3.14 (terminate_workers)
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        deadline = time.monotonic() + STOP_GRACE_S
        for process in processes:
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join()


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: signals are the main thread's business
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def run_suite(suite: Suite, pilot_set: PilotSet, seed: int = 0, workers: int = 1,
              on_progress: Progress | None = None, only: Sequence[str] | None = None) -> dict:
    """Fly every condition the pilot set can fly (or those of them named in ``only``: each still on
    its own seeds, the flights of the whole suite's run); the table rows, overall figures and episodes."""
    own = pilot_aircraft(pilot_set)
    runnable, skipped = [], []
    for i, condition in enumerate(suite.conditions):
        if only is not None and condition.name not in only:
            continue
        (runnable if pilots_for(pilot_set, condition) is not None else skipped).append(i)
    items = [(i, e, seeds_of(i, seed) + e) for i in runnable for e in range(suite.conditions[i].episodes)]
    episodes: dict[int, list[dict]] = {i: [] for i in runnable}
    if workers <= 1:
        for i, e, s in items:
            _, row = _fly(pilot_set, suite, i, e, s)
            episodes[i].append(row)
            if on_progress:
                on_progress(suite.conditions[i].name, row)
    else:
        with worker_pool(workers) as pool:
            futures = submit_all(pool, _fly, [(pilot_set, suite, i, e, s) for i, e, s in items])
            for future in as_completed(futures):
                i, row = future.result()
                episodes[i].append(row)
                if on_progress:
                    on_progress(suite.conditions[i].name, row)
    rows = []
    for i in runnable:
        condition = suite.conditions[i]
        flown = sorted(episodes[i], key=lambda r: r["episode"])
        episodes[i] = flown
        rows.append(summarise(condition, flown, pilot_set.label, condition_aircraft(condition, own)))
    return {
        "suite": suite.name, "source": suite.source, "pilot": pilot_set.label, "aircraft": own, "seed": seed,
        "after_success_s": suite.after_success_s, "rows": rows, "overall": overall(rows),
        "skipped": [suite.conditions[i].name for i in skipped],
        "episodes": {suite.conditions[i].name: episodes[i] for i in runnable},
    }


def as_json(result: dict, with_episodes: bool = False) -> dict:
    out = {k: v for k, v in result.items() if with_episodes or k != "episodes"}
    return json_safe(out)


def conditions_flown(result: dict) -> Sequence[str]:
    return [r["condition"] for r in result["rows"]]
