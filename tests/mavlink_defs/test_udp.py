"""The one MAVLink UDP endpoint (mavlink_defs.udp): loopback, a large receive buffer, a bounded
drain, each datagram parsed on its own, a held port named."""
from __future__ import annotations

import socket
from pathlib import Path

import pytest

from modpilot.mavlink_defs import modpilot as dialect
from modpilot.mavlink_defs import udp
from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID, OWN_SYSID
from modpilot.mavlink_defs.port_holder import PortInUse
from modpilot.mavlink_defs.udp import RECEIVE_BUFFER_BYTES, UdpEndpoint


@pytest.fixture
def endpoint():
    e = UdpEndpoint(dialect)
    yield e
    e.close()


def _heartbeat() -> bytes:
    mav = dialect.MAVLink(None, srcSystem=OWN_SYSID, srcComponent=AUTOPILOT_COMPID)
    return pack(dialect.MAVLink_heartbeat_message(dialect.MAV_TYPE_FIXED_WING, dialect.MAV_AUTOPILOT_GENERIC, 0, 0,
                                                  dialect.MAV_STATE_ACTIVE, 3), mav)


def _send(endpoint: UdpEndpoint, *datagrams: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for data in datagrams:
            s.sendto(data, ("127.0.0.1", endpoint.port))
    assert endpoint.wait(2.0)


def test_it_binds_loopback_with_a_large_receive_buffer(endpoint):
    host, port = endpoint.sock.getsockname()
    assert host == "127.0.0.1" and port == endpoint.port > 0
    cap = int(Path("/proc/sys/net/core/rmem_max").read_text())  # the kernel caps (and doubles) the request
    assert endpoint.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) >= min(RECEIVE_BUFFER_BYTES, cap)
    assert endpoint.sock.getblocking() is False


def test_each_datagram_is_parsed_on_its_own_and_the_bad_parts_are_counted(endpoint):
    good = _heartbeat()
    _send(endpoint, good[:-3], good + b"\x00junk", good)
    parsed = [endpoint.parser.parse(data) for data, _ in endpoint.datagrams()]
    assert [(len(msgs), bad) for msgs, bad in parsed] == [(0, 1), (1, 1), (1, 0)]
    assert endpoint.parser.counters["truncated"] == 1


def test_the_drain_is_bounded_and_until_stops_it(endpoint, monkeypatch):
    monkeypatch.setattr(udp, "MAX_DATAGRAMS_PER_POLL", 3)
    _send(endpoint, *[bytes([i]) for i in range(5)])
    assert [d for d, _ in endpoint.datagrams()] == [b"\x00", b"\x01", b"\x02"]  # the rest waits for the next poll
    seen = []
    for data, _ in endpoint.datagrams(until=lambda: len(seen) == 1):  # the picture is complete after one
        seen.append(data)
    assert seen == [b"\x03"]
    assert [d for d, _ in endpoint.datagrams()] == [b"\x04"]


def test_a_held_port_names_its_holder_and_what_it_is_for(endpoint):
    with pytest.raises(PortInUse, match=rf"udp 127\.0\.0\.1:{endpoint.port} is in use by pid \d+ .*: the monitor"):
        UdpEndpoint(dialect, port=endpoint.port, in_use="the monitor listens there")
    with pytest.raises(OSError) as raw:  # without words for it: the bind's own error
        UdpEndpoint(dialect, port=endpoint.port)
    assert not isinstance(raw.value, PortInUse)
