"""MAVLink over UDP, framing only: packing with the sender's sequence number, parsing per datagram.

pymavlink's ``msg.pack(mav)`` frames a message with ``mav.seq`` but only ``mav.send()``
advances it; we send on our own sockets, so :func:`pack` advances it. Each (link, sysid,
compid) then counts 0..255 as MAVLink expects, and a receiver's gap in ``seq`` is a lost packet.

UDP carries whole frames, so a receiver parses each datagram on its own
(:class:`DatagramParser`): the parser starts afresh for every datagram, so a truncated or
corrupted frame is one bad datagram and cannot swallow the bytes of the next one. Nothing
in a datagram can raise out of it; what was bad is counted, by reason:

==============  ==========================================================
``bad_crc``     a whole frame whose checksum (CRC with CRC_EXTRA) is wrong
``bad_data``    bytes that start no frame, or a frame pymavlink cannot decode
``unknown_msgid``  a frame of a message id the dialect does not define
``truncated``   the start of a frame that the datagram ends before its end
==============  ==========================================================
"""
from __future__ import annotations

from collections import Counter

BAD_REASONS = ("bad_crc", "bad_data", "unknown_msgid", "truncated")


def pack(msg, mav) -> bytes:
    data = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return data


class DatagramParser:
    """Parses one datagram at a time into the valid messages it holds.

    ``counters``: where the bad parts are counted by reason (``BAD_REASONS``); pass a link's
    own Counter to count into it, or leave it out for a fresh one. The dialect is passed in.
    """

    def __init__(self, dialect, counters: Counter | None = None):
        self.d = dialect
        self.counters = Counter() if counters is None else counters
        self._decoder = self._fresh()

    def _fresh(self):
        decoder = self.d.MAVLink(None)
        decoder.robust_parsing = True  # bad bytes come back as BAD_DATA instead of raising
        return decoder

    def parse(self, data: bytes) -> tuple[list, int]:
        """(the valid messages of ``data``, how many bad parts it held -- also counted by reason)."""
        d = self._decoder
        d.buf, d.buf_index, d.expected_length = bytearray(), 0, self.d.HEADER_LEN_V1 + 2
        good, bad = [], 0
        try:
            msg = d.parse_char(data)
            while msg is not None:
                kind = msg.get_type()
                if kind == "BAD_DATA":
                    self.counters["bad_crc" if "CRC" in str(getattr(msg, "reason", "")) else "bad_data"] += 1
                    bad += 1
                elif kind.startswith("UNKNOWN"):
                    self.counters["unknown_msgid"] += 1
                    bad += 1
                else:
                    good.append(msg)
                msg = d.parse_char(b"")
            if d.buf_len() > 0:  # the start of a frame that never ends: truncated, or a length bit flipped
                self.counters["truncated"] += 1
                bad += 1
        except Exception:  # a frame pymavlink cannot decode: one bad datagram, a fresh parser
            self.counters["bad_data"] += 1
            bad += 1
            self._decoder = self._fresh()
        return good, bad
