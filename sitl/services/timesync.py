"""The time synchronisation protocol (TIMESYNC): the SITL answers with its sim clock.

A request has ``tc1`` 0 and the sender's clock in ``ts1``; the answer echoes ``ts1`` and
puts our clock, in nanoseconds of sim time, in ``tc1``. Answers (``tc1`` != 0) that
reach us are not requests and get nothing.
"""
from __future__ import annotations


def timesync_reply(dialect, msg, sim_s: float) -> list:
    """The TIMESYNC answer to ``msg`` (a list: empty for anything but a request)."""
    if msg.tc1 != 0:
        return []
    return [dialect.MAVLink_timesync_message(int(sim_s * 1e9), msg.ts1)]
