"""companion.link against junk and spoofers, over real UDP sockets on loopback (in-process, fast).

The vehicle here is a plain socket sending frames our dialect encodes; the whole flight
through a flood, with the real SITL and companion processes, is in test_link_flood.py.
"""
import random
import socket
import time

import pytest

from modpilot.companion.link import NoVehicle, VehicleLink
from modpilot.mavlink_defs import modpilot as dialect
from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID, OWN_SYSID, TARGET_COMPID, TARGET_SYSID
from modpilot.mavlink_defs.port_holder import PortInUse


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Sender:
    """A UDP socket that sends MAVLink frames as (sysid, compid) to the link's port."""

    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.to = ("127.0.0.1", port)
        self.encoders = {}

    def frame(self, msg, sysid: int = OWN_SYSID, compid: int = AUTOPILOT_COMPID) -> bytes:
        mav = self.encoders.setdefault((sysid, compid), dialect.MAVLink(None, srcSystem=sysid, srcComponent=compid))
        return pack(msg, mav)

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.to)

    def close(self) -> None:
        self.sock.close()


def heartbeat():
    return dialect.MAVLink_heartbeat_message(dialect.MAV_TYPE_FIXED_WING, dialect.MAV_AUTOPILOT_GENERIC, 0, 0,
                                             dialect.MAV_STATE_ACTIVE, 3)


def position(t_ms: int, lat_deg: float):
    return dialect.MAVLink_global_position_int_message(t_ms, int(lat_deg * 1e7), int(8.5e7), 7_000_000, 2_000,
                                                       150, 0, 0, 9000)


@pytest.fixture
def link():
    link = VehicleLink(dialect, port=_free_udp_port())
    yield link
    link.close()


def _drain(link, seconds: float = 0.3) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        link.poll(0.02)


def test_the_first_autopilot_heartbeat_names_the_vehicle_and_nobody_else_is_heard(link):
    vehicle, spoofer = Sender(link.port), Sender(link.port)
    try:
        spoofer.send(spoofer.frame(heartbeat(), TARGET_SYSID, TARGET_COMPID))  # not the own-ship autopilot
        spoofer.send(spoofer.frame(position(5, 10.0)))  # telemetry before any heartbeat: nobody's yet
        _drain(link)
        assert link.vehicle_addr is None and not link.own.complete
        vehicle.send(vehicle.frame(heartbeat()))
        vehicle.send(vehicle.frame(position(100, 47.0)))
        _drain(link)
        assert link.vehicle_addr == vehicle.sock.getsockname()
        # a spoofer with valid frames of the own-ship and the target, from another socket
        for t_ms in range(200, 2200, 100):
            spoofer.send(spoofer.frame(heartbeat()))
            spoofer.send(spoofer.frame(position(t_ms, 10.0)))
            spoofer.send(spoofer.frame(position(t_ms, 10.0), TARGET_SYSID, TARGET_COMPID))
        _drain(link)
        assert link.own.lat_deg == pytest.approx(47.0) and link.own.position_ms == 100
        assert link.target.position_ms == -1  # nothing of the spoofer's target either
        assert link.counters.foreign == 60
        # and our replies go to the vehicle, not to whoever sent last
        link.send_heartbeat(dialect.MAV_STATE_ACTIVE)
        vehicle.sock.settimeout(1.0)
        data, _ = vehicle.sock.recvfrom(65535)
        assert dialect.MAVLink(None).parse_buffer(data)[0].get_type() == "HEARTBEAT"
    finally:
        vehicle.close()
        spoofer.close()


def test_a_broken_datagram_cannot_poison_the_next_one(link):
    vehicle = Sender(link.port)
    rng = random.Random(0)
    try:
        vehicle.send(vehicle.frame(heartbeat()))
        _drain(link, 0.1)
        good = 0
        for i in range(300):
            frame = vehicle.frame(position(1000 + i, 47.0))
            broken = [frame[: rng.randrange(1, len(frame))],  # truncated: a length the parser waits for
                      bytes([frame[0]]) + bytes([frame[1] ^ 0x40]) + frame[2:],  # a flipped bit in the length
                      bytearray(frame),  # a flipped bit in the payload: the CRC fails
                      bytes(rng.randrange(256) for _ in range(rng.randrange(1, 280)))]  # random bytes
            broken[2][10 + i % (len(frame) - 12)] ^= 1 << (i % 8)
            vehicle.send(bytes(broken[i % len(broken)]))
            vehicle.send(frame)  # the next datagram is whole: it must be read
            good += 1
            if i % 20 == 0:
                _drain(link, 0.02)
        _drain(link)
        assert link.own.position_ms == 1000 + 299
        assert link.counters.received == 1 + good  # the heartbeat and every whole frame
        assert link.counters.bad >= 300  # every broken datagram is counted (and dropped)
    finally:
        vehicle.close()


def test_a_parameter_is_read_from_the_vehicle_and_a_silent_vehicle_is_a_typed_error(link):
    vehicle = Sender(link.port)
    try:
        with pytest.raises(NoVehicle, match="no vehicle yet"):
            link.read_param("MP_RUN_ID", 0.1)
        vehicle.send(vehicle.frame(heartbeat()))
        link.wait_vehicle(2.0)
        vehicle.sock.settimeout(2.0)
        stray = Sender(link.port)  # a stray socket answering for the vehicle is not heard
        stray.send(vehicle.frame(dialect.MAVLink_param_value_message(b"MP_RUN_ID", 7.0, 9, 1, 0)))
        stray.close()
        with pytest.raises(NoVehicle, match="did not answer PARAM_REQUEST_READ MP_RUN_ID within 0.3 s"):
            link.read_param("MP_RUN_ID", 0.3)
        request = dialect.MAVLink(None).parse_buffer(vehicle.sock.recvfrom(65535)[0])[0]
        assert request.get_type() == "PARAM_REQUEST_READ" and request.param_id == "MP_RUN_ID"
        assert (request.target_system, request.target_component, request.param_index) == (OWN_SYSID,
                                                                                          AUTOPILOT_COMPID, -1)
        vehicle.send(vehicle.frame(dialect.MAVLink_param_value_message(b"MP_RUN_ID", 1234.0, 9, 1, 0)))
        assert link.read_param("MP_RUN_ID", 2.0) == 1234.0
    finally:
        vehicle.close()


def test_a_busy_port_names_its_holder(link):
    with pytest.raises(PortInUse, match=rf"udp 127.0.0.1:{link.port} is in use by pid \d+ .*the companion listens"):
        VehicleLink(dialect, port=link.port)
