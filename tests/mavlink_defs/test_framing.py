"""One datagram, one parse: bad parts are counted by reason and never reach the next datagram."""
from collections import Counter

from modpilot.mavlink_defs import modpilot as dialect
from modpilot.mavlink_defs.framing import DatagramParser, pack
from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID, OWN_SYSID


def _frame(seq_from=None) -> bytes:
    mav = seq_from or dialect.MAVLink(None, srcSystem=OWN_SYSID, srcComponent=AUTOPILOT_COMPID)
    return pack(dialect.MAVLink_attitude_message(1000, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0), mav)


def test_whole_frames_parse_and_pack_advances_the_sequence():
    mav = dialect.MAVLink(None, srcSystem=OWN_SYSID, srcComponent=AUTOPILOT_COMPID)
    parser = DatagramParser(dialect)
    first, second = _frame(mav), _frame(mav)
    messages, bad = parser.parse(first + second)  # two frames in one datagram
    assert bad == 0 and [m.get_seq() for m in messages] == [0, 1] and messages[0].get_type() == "ATTITUDE"


def test_each_bad_kind_is_counted_and_the_next_datagram_is_whole():
    counters = Counter()
    parser = DatagramParser(dialect, counters)
    frame = _frame()
    flipped = bytearray(frame)
    flipped[12] ^= 0x01  # a payload bit: the CRC no longer matches
    unknown = bytearray(pack(dialect.MAVLink_heartbeat_message(1, 2, 0, 0, 4, 3),
                             dialect.MAVLink(None, srcSystem=OWN_SYSID)))
    assert parser.parse(frame[:7]) == ([], 1)  # truncated: the parser would wait for the rest
    assert parser.parse(bytes(flipped))[1] == 1
    assert parser.parse(b"\x00\x01junk")[1] >= 1
    unknown[7:10] = (45199).to_bytes(3, "little")  # a message id nobody defines
    parser.parse(bytes(unknown))
    assert counters["truncated"] == 1 and counters["bad_crc"] >= 1 and counters["bad_data"] >= 1
    assert counters["bad_crc"] + counters["unknown_msgid"] >= 2
    messages, bad = parser.parse(frame)  # nothing left over from the truncated one
    assert bad == 0 and len(messages) == 1
