"""PROTOCOL_VERSION (message 300), which the common.xml shipped with pymavlink 2.4.50 no longer defines.

MAVLink moved PROTOCOL_VERSION out of common.xml (mavlink/mavlink #2318) and is deprecating
it, but QGroundControl still asks PX4-like vehicles for it (MAV_CMD_REQUEST_MESSAGE 300,
older versions MAV_CMD_REQUEST_PROTOCOL_VERSION) and falls back to MAVLink 1 without an
answer. It is a MAVLink 2 message (id > 255): it can only travel in v2 frames.

Fields (in wire order, as the message was defined): ``version``, ``min_version``,
``max_version`` (uint16, MAVLink version x 100), ``spec_version_hash``,
``library_version_hash`` (uint8[8], the first bytes of a git hash; 0 = unknown).
``CRC_EXTRA`` is what mavgen computes for that definition. If our dialect (modpilot.xml)
ever carries the message again, the dialect's class is used instead.
"""
from __future__ import annotations

import struct

MSG_ID = 300
MSG_NAME = "PROTOCOL_VERSION"
CRC_EXTRA = 217
PAYLOAD = struct.Struct("<HHH8B8B")
MAVLINK1, MAVLINK2 = 100, 200  # PROTOCOL_VERSION.version: MAVLink version x 100

_classes: dict[object, type] = {}


def protocol_version_class(dialect) -> type:
    """The PROTOCOL_VERSION message class for ``dialect`` (its own if it defines one)."""
    own = getattr(dialect, "MAVLink_protocol_version_message", None)
    if own is not None:
        return own
    if dialect not in _classes:
        class MAVLink_protocol_version_message(dialect.MAVLink_message):
            id = MSG_ID
            msgname = MSG_NAME
            fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
            ordered_fieldnames = list(fieldnames)
            crc_extra = CRC_EXTRA

            def __init__(self, version: int, min_version: int, max_version: int, spec_version_hash: list[int],
                         library_version_hash: list[int]):
                dialect.MAVLink_message.__init__(self, MSG_ID, MSG_NAME)
                self._fieldnames = self.fieldnames
                self._instance_field, self._instance_offset = None, -1
                self.version, self.min_version, self.max_version = version, min_version, max_version
                self.spec_version_hash = list(spec_version_hash)
                self.library_version_hash = list(library_version_hash)

            def pack(self, mav, force_mavlink1: bool = False) -> bytes:
                payload = PAYLOAD.pack(self.version, self.min_version, self.max_version, *self.spec_version_hash,
                                       *self.library_version_hash)
                return self._pack(mav, CRC_EXTRA, payload, force_mavlink1=False)  # v2 only: id > 255

        _classes[dialect] = MAVLink_protocol_version_message
    return _classes[dialect]


def protocol_version(dialect):
    """Ours: MAVLink 2 in use, MAVLink 1 and 2 understood (we parse v1 frames, send v2), no hashes."""
    return protocol_version_class(dialect)(MAVLINK2, MAVLINK1, MAVLINK2, [0] * 8, [0] * 8)


def decode_payload(payload: bytes) -> dict:
    """The fields of a PROTOCOL_VERSION payload (MAVLink 2 strips trailing zeros: padded back)."""
    values = PAYLOAD.unpack(payload.ljust(PAYLOAD.size, b"\0"))
    return {"version": values[0], "min_version": values[1], "max_version": values[2],
            "spec_version_hash": list(values[3:11]), "library_version_hash": list(values[11:19])}
