"""A standard MAVLink telemetry log (.tlog): each record is an 8-byte big-endian timestamp
in microseconds since the Unix epoch followed by one raw MAVLink packet -- what MAVProxy
writes and ``mavlogdump.py`` / ``mavutil.mavlink_connection(path)`` read.

pymavlink's ``setup_logfile`` writes nothing on UDP links, hence this writer. Timestamps
follow the sim clock (the wall-clock time at start plus sim time), so a replay shows the
flight's own timing whatever the speed factor was.
"""
from __future__ import annotations

import struct
import time
from pathlib import Path


class TlogWriter:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("wb")
        self._epoch_us = int(time.time() * 1e6)
        self.records = 0

    def write(self, sim_time_s: float, packet: bytes) -> None:
        self._file.write(struct.pack(">Q", self._epoch_us + int(sim_time_s * 1e6)) + packet)
        self.records += 1

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
