"""Pacing the SITL's ticks against the wall clock (real time and K x real time).

Tick k (counted from 0) is due at ``start + (k + 1) * tick_s / speed`` of wall time. The
vehicle sleeps in ``select()`` on its sockets until shortly before, reading what arrives,
then spins the last stretch: ``select()`` wakes up late by up to a few ms, so the final
1.5 ms (at most a tenth of a tick, so fast speed factors do not burn a core) is busy-waited.
How late each tick really ran is kept (the ``lag_ms`` of the status).
"""
from __future__ import annotations

import time
from collections import deque
from typing import Callable

SPIN_S = 0.0015  # busy-wait at most this long before a tick
LAG_SAMPLES = 200_000


class Pacer:
    """When the next tick is due in wall time, and how late each tick started."""

    def __init__(self, tick_s: float, speed: float):
        self.period_s = tick_s / speed
        self.started_wall = time.perf_counter()
        self.lag_s: deque[float] = deque(maxlen=LAG_SAMPLES)

    def wait_for_tick(self, ticks_done: int, read: Callable[[float], None]) -> None:
        """Return when tick ``ticks_done`` is due; ``read(timeout_s)`` waits on input meanwhile."""
        due_wall = self.started_wall + (ticks_done + 1) * self.period_s
        read(due_wall - time.perf_counter() - min(SPIN_S, 0.1 * self.period_s))
        while time.perf_counter() < due_wall:
            pass
        self.lag_s.append(time.perf_counter() - due_wall)

    def lag_ms(self) -> dict[str, float | None]:
        """p50 / p99 / max of the lag of wall time behind sim time, in ms (None before a tick)."""
        lags = sorted(self.lag_s)
        if not lags:
            return {"p50": None, "p99": None, "max": None}

        def pct(q: float) -> float:
            return lags[min(len(lags) - 1, int(q * len(lags)))] * 1000
        return {"p50": pct(0.5), "p99": pct(0.99), "max": lags[-1] * 1000}
