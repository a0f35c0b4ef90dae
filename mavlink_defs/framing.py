"""Packing a message for the wire with the sender's sequence number.

pymavlink's ``msg.pack(mav)`` frames a message with ``mav.seq`` but only ``mav.send()``
advances it; we send on our own sockets, so we advance it here. Each (link, sysid, compid)
then counts 0..255 as MAVLink expects, and a receiver's gap in ``seq`` is a lost packet.
"""
from __future__ import annotations


def pack(msg, mav) -> bytes:
    data = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return data
