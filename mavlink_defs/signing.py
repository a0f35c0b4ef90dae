"""MAVLink 2 message signing, as both sides use it: the key file, the clock, the signature.

The secret is a 32-byte file (``--signing-key``), the same file given to the SITL and the
companion. A signed frame ends with 13 bytes: link id (1), timestamp (6, little-endian,
10 us units since ``SIGNING_EPOCH_S``), signature (6: the first 6 bytes of
SHA-256(key + frame up to and including the timestamp)) -- MAVLink's signing spec.
"""
from __future__ import annotations

import hashlib
import struct
import time
from pathlib import Path
from typing import NamedTuple

SIGNING_EPOCH_S = 1_420_070_400  # 2015-01-01 00:00 UTC, the signing clock's origin
KEY_BYTES = 32
MAVLINK_IFLAG_SIGNED = 0x01  # incompat_flags bit of a signed MAVLink 2 frame
SIGNATURE_BYTES = 13  # link id + timestamp + signature


class SigningKeyError(ValueError):
    """A signing key file that cannot be used (missing, or not exactly 32 bytes)."""


def read_signing_key(path: str | Path) -> bytes:
    """The secret of a signing key file: exactly ``KEY_BYTES`` bytes."""
    try:
        key = Path(path).read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"signing key {path}: cannot read it ({exc.strerror})") from None
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"signing key {path}: expected exactly {KEY_BYTES} bytes, got {len(key)}")
    return key


def signing_timestamp(now_unix_s: float | None = None) -> int:
    """The signing clock now: 10 us units since ``SIGNING_EPOCH_S``."""
    return int(((time.time() if now_unix_s is None else now_unix_s) - SIGNING_EPOCH_S) * 1e5)


def sign_outgoing(mav, key: bytes) -> None:
    """Make pymavlink encoder ``mav`` sign everything it packs with ``key``, clock from now."""
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = signing_timestamp()


class Signature(NamedTuple):
    link_id: int
    timestamp: int  # 10 us units since SIGNING_EPOCH_S
    valid: bool  # the signature matches the key


def check_signature(key: bytes, frame: bytes) -> Signature | None:
    """The signature of one whole MAVLink frame checked against ``key``; None for an unsigned frame."""
    if len(frame) < 12 + SIGNATURE_BYTES or frame[0] != 0xFD or not (frame[2] & MAVLINK_IFLAG_SIGNED):
        return None
    tlow, thigh = struct.unpack("<IH", frame[-12:-6])
    digest = hashlib.sha256(key + frame[:-6]).digest()[:6]
    return Signature(frame[-13], tlow + (thigh << 32), digest == frame[-6:])
