"""A DAgger run's flights in worker processes (``modpilot train --algo dagger --workers N``).

An iteration's flights and an evaluation's are independent once their seeds are drawn: each
builds its own env from its seed, the teacher and the student are reset at its start, and
the student's weights do not change until the fit. So they can fly side by side, in
processes forked from the run (they inherit the teacher, the student and the run's settings;
nothing is pickled but a flight's seed and its result), and come back in the order they were
asked for: the data set, the evaluations and every number after them are those of one
process (``tests/training/test_dagger_workers.py``).

The run's CPU-minutes count the workers too (``process_cpu_s``: this process and its
children that have ended, as ``os.wait4`` reports a whole process tree): ``--cpu-minutes``
and the card stay the CPU the run cost, not its wall time.

Ctrl-C is the parent's alone: the workers ignore SIGINT, and the parent, polling its stop
flag while they fly, ends them (``suite_runner.stop_workers``) and drops the iteration as a
one-process run does.
"""
from __future__ import annotations

import multiprocessing
import resource
import signal
import time
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from typing import Any, Callable, Sequence

from .suite_runner import stop_workers, submit_all

POLL_S = 0.2  # how often the parent looks at its stop flag while the workers fly

_RUN: Any = None  # the run whose method a forked worker calls (set in the parent just before the fork)


def process_cpu_s() -> float:
    """CPU seconds (user + system) of this process and of its children that have ended."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def _init_forked() -> None:
    import torch

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the run's stop handler is the parent's: terminate ends a worker
    torch.set_num_threads(1)


def _call(method: str, args: tuple) -> Any:
    return getattr(_RUN, method)(*args)


def fly_all(run: Any, method: str, calls: Sequence[tuple], workers: int, check_stop: Callable[[], None]) -> list:
    """``run.<method>(*args)`` for each ``args`` of ``calls``, the results in their order: in this
    process when ``workers`` is 1, else in up to ``workers`` forked processes, ``check_stop`` polled
    meanwhile (whatever it raises ends the workers and is raised here)."""
    if workers <= 1 or len(calls) <= 1:
        return [getattr(run, method)(*args) for args in calls]
    global _RUN
    _RUN = run
    try:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(calls)), mp_context=multiprocessing.get_context("fork"),
                                   initializer=_init_forked)
        try:
            futures = submit_all(pool, _call, [(method, args) for args in calls])
            pending = set(futures)
            while pending:
                check_stop()
                done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_EXCEPTION)
                for future in done:
                    future.result()  # a worker's error: here, at once
            results = [future.result() for future in futures]
        except BaseException:
            stop_workers(pool)
            raise
        pool.shutdown(wait=True)  # joined: their CPU is in RUSAGE_CHILDREN from here on
    finally:
        _RUN = None
    return results
