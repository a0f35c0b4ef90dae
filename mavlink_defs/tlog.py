"""A standard MAVLink telemetry log (.tlog): each record is an 8-byte big-endian timestamp
in microseconds since the Unix epoch followed by one raw MAVLink packet -- what MAVProxy
writes and ``mavlogdump.py`` / ``mavutil.mavlink_connection(path)`` read.

pymavlink's ``setup_logfile`` writes nothing on UDP links, hence this writer. Timestamps
follow the sim clock (the wall-clock time at start plus sim time), so a replay shows the
flight's own timing whatever the speed factor was. Part of the wire contract: the SITL
(``--tlog``) and the monitor (``--record``) write it, flight records and ``modpilot tlog`` read it.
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

    def write_now(self, packet: bytes) -> None:
        """A record stamped with the wall clock (what a ground station hears, when it hears it)."""
        self._file.write(struct.pack(">Q", int(time.time() * 1e6)) + packet)
        self.records += 1

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


def read_tlog(path: str | Path, dialect=None):
    """Yield ``(time_s, message)`` for every record of a tlog, in order (time in Unix seconds).

    Packets are framed by their own header (MAVLink 1 ``0xFE`` or 2 ``0xFD``, signed or not),
    so a damaged packet costs only itself; messages the dialect does not know are skipped.
    """
    if dialect is None:
        from modpilot.mavlink_defs import modpilot as dialect
    data = Path(path).read_bytes()
    parser = dialect.MAVLink(None)
    parser.robust_parsing = True
    i = 0
    while i + 8 + 8 <= len(data):
        (t_us,) = struct.unpack(">Q", data[i:i + 8])
        start = i + 8
        magic, length = data[start], data[start + 1]
        if magic == 0xFD:
            size = 10 + length + 2 + (13 if data[start + 2] & 0x01 else 0)
        elif magic == 0xFE:
            size = 6 + length + 2
        else:
            raise ValueError(f"{path}: byte {start} is {magic:#04x}, expected a MAVLink start (0xFD or 0xFE): "
                             "not a tlog, or a damaged one")
        packet = data[start:start + size]
        i = start + size
        try:
            msg = parser.decode(bytearray(packet))
        except Exception:  # CRC or an unknown message: skip this one packet
            continue
        yield t_us / 1e6, msg
