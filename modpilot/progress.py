"""Progress bars for long commands (rich, on stderr so that --json output stays clean), and the one
line a long command says when Ctrl-C stops it."""
from __future__ import annotations

import time
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
    TimeRemainingColumn


@contextmanager
def episode_progress(total: int, what: str):
    """Yields ``on_episode(row)`` for ``training.evaluate``: a bar with the running success rate."""
    console = Console(stderr=True)
    counts = {"done": 0, "success": 0}
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
                  TimeElapsedColumn(), TimeRemainingColumn(), console=console, transient=True,
                  disable=not console.is_terminal) as bar:
        task = bar.add_task(what, total=total, rate="")

        plain_every = None if console.is_terminal else max(1, total // 20)  # piped: a line every 5 %
        started = time.monotonic()

        def on_episode(row: dict) -> None:
            counts["done"] += 1
            counts["success"] += bool(row["success"])
            rate = f"success {counts['success'] / counts['done']:.0%}"
            bar.update(task, advance=1, rate=rate)
            if plain_every and (counts["done"] % plain_every == 0 or counts["done"] == total):
                console.print(f"{what}: {counts['done']}/{total} flights, {rate}, "
                              f"{(time.monotonic() - started) / 60.0:.1f} min", markup=False, highlight=False)

        yield on_episode


class TrainingProgress:
    """A training run's progress (``training.train``'s ``display``), on stderr.

    On a terminal: a bar towards the limit of the budget that will stop the run (its share of it,
    the time left at the rate so far) and, while an evaluation flies, a bar of its flights.
    Piped (not a terminal): plain lines, one per 5 % of the budget (``training.budget.PlainProgress``);
    the evaluations' own lines come through the run's log either way."""

    def __init__(self, what: str, console: Console | None = None):
        self.console = console or Console(stderr=True)
        self.what = what
        self.plain = None
        if not self.console.is_terminal:
            from modpilot.training.budget import PlainProgress

            self.plain = PlainProgress(lambda text: self.console.print(text, markup=False, highlight=False,
                                                                      soft_wrap=True))
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(bar_width=24),
                            TextColumn("{task.percentage:>3.0f}%"), TextColumn("{task.fields[figures]}"),
                            TimeElapsedColumn(), TimeRemainingColumn(),
                            console=self.console, transient=True, disable=self.plain is not None)
        self.task = self.flights = None

    def __enter__(self) -> "TrainingProgress":
        self.bar.start()
        return self

    def __exit__(self, *_exc) -> None:
        self.bar.stop()

    def budget(self, share: float, text: str) -> None:
        if self.plain is not None:
            self.plain.budget(share, text)
        elif self.task is None:  # a resumed run starts part of the way in: its rate counts from there
            self.task = self.bar.add_task(self.what, total=1000, completed=round(1000 * share), figures=text)
        else:
            self.bar.update(self.task, completed=round(1000 * share), figures=text)

    def evaluating(self, flights: int) -> None:
        if self.plain is None:
            self.flights = self.bar.add_task("  evaluating", total=flights, figures="fixed seeds")

    def flown(self) -> None:
        if self.flights is not None:
            self.bar.advance(self.flights)

    def evaluated(self) -> None:
        if self.flights is not None:
            self.bar.remove_task(self.flights)
            self.flights = None


INTERRUPTED_EXIT = 130  # 128 + SIGINT: what a shell reports for a command stopped by Ctrl-C


def interrupted(what: str) -> int:
    """Ctrl-C: one line on stderr, ``interrupted: <what>``; returns the exit code, 130 (and readies a quick exit)."""
    Console(stderr=True).print(f"interrupted: {what}", markup=False, highlight=False, soft_wrap=True)
    quick_exit()
    return INTERRUPTED_EXIT


def quick_exit() -> None:
    """Before a command ends on Ctrl-C: the interpreter's exit need not garbage-collect torch's objects
    one by one (a second of the two seconds Ctrl-C may take, on two busy cores); files are closed by
    then, and what the exit frees it frees all the same."""
    import gc

    gc.freeze()
