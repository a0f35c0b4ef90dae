"""Signing as both sides use it: the key file, the clock, a signature checked and tampered with."""
import pytest

from modpilot.mavlink_defs import modpilot as dialect
from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import COMPANION_COMPID, OWN_SYSID
from modpilot.mavlink_defs.signing import (SIGNING_EPOCH_S, SigningKeyError, check_signature, read_signing_key,
                                           sign_outgoing, signing_timestamp)

KEY = bytes(range(32))


def test_the_key_file_must_hold_exactly_32_bytes(tmp_path):
    (tmp_path / "good.key").write_bytes(KEY)
    (tmp_path / "short.key").write_bytes(KEY[:31])
    assert read_signing_key(tmp_path / "good.key") == KEY
    with pytest.raises(SigningKeyError, match="expected exactly 32 bytes, got 31"):
        read_signing_key(tmp_path / "short.key")
    with pytest.raises(SigningKeyError, match="cannot read"):
        read_signing_key(tmp_path / "missing.key")


def test_the_clock_counts_10_us_from_2015():
    assert signing_timestamp(SIGNING_EPOCH_S + 1.5) == 150_000


def test_a_signed_frame_checks_out_and_a_tampered_one_does_not():
    mav = dialect.MAVLink(None, srcSystem=OWN_SYSID, srcComponent=COMPANION_COMPID)
    sign_outgoing(mav, KEY)
    frame = pack(dialect.MAVLink_manual_control_message(OWN_SYSID, 1, 2, 3, 4, 0), mav)
    signature = check_signature(KEY, frame)
    assert signature is not None and signature.valid and signature.timestamp >= signing_timestamp() - 100_000
    assert not check_signature(bytes(32), frame).valid  # another key
    tampered = bytearray(frame)
    tampered[11] ^= 0x01
    assert not check_signature(KEY, bytes(tampered)).valid
    unsigned = pack(dialect.MAVLink_manual_control_message(OWN_SYSID, 1, 2, 3, 4, 0), dialect.MAVLink(None))
    assert check_signature(KEY, unsigned) is None
