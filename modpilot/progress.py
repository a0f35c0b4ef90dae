"""Progress bars for long commands (rich, on stderr so that --json output stays clean)."""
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
