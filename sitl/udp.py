"""One MAVLink-over-UDP endpoint of the SITL: a socket, a decoder, an encoder per sysid, counters.

The SITL sends from its own socket, connected to a fixed peer (e.g. 127.0.0.1:14550);
whoever listens there replies to the socket's address, so replies arrive on the same
socket (only the peer's replies: a connected UDP socket filters the rest). Every
datagram is decoded with the dialect passed in; nothing bad in it stops the vehicle: it is
counted and dropped.

The socket is ``mavlink_defs.udp.UdpEndpoint`` (bound, 1 MiB receive buffer, bounded drain),
as the companion's and the monitor's are; each datagram is parsed on its own
(``mavlink_defs.framing.DatagramParser``, counting the bad parts by reason into the link's
counters). Signing (MAVLink 2, ``mavlink_defs.signing``): when a key is given, incoming
messages are verified here, not by pymavlink's parser -- pymavlink updates a stream's replay
timestamp *before* checking the signature, so one forged frame with a future timestamp would
lock out the real sender. We update the timestamp only after the signature checks out.
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass

from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID, OWN_SYSID
from modpilot.mavlink_defs.signing import check_signature, sign_outgoing
from modpilot.mavlink_defs.udp import UdpEndpoint


@dataclass(frozen=True)
class Endpoint:
    bind_host: str
    bind_port: int  # 0 = any free port
    peer_host: str
    peer_port: int


class UdpLink(UdpEndpoint):
    """A named MAVLink endpoint. ``poll()`` returns the valid messages that arrived."""

    def __init__(self, name: str, endpoint: Endpoint, dialect, signing_key: bytes | None = None,
                 tlog=None):
        self.name = name
        self.endpoint = endpoint
        self.dialect = dialect
        self.peer = (endpoint.peer_host, endpoint.peer_port)
        self.counters: Counter[str] = Counter()  # the parser's too: bad_crc, bad_data, unknown_msgid, truncated
        # Connected to the peer: replies from it arrive here, and the kernel reports "port
        # unreachable" when nobody listens there, so an unheard stream can pause.
        super().__init__(dialect, endpoint.bind_host, endpoint.bind_port, peer=self.peer, counters=self.counters)
        self.bound_port = self.port
        self.reply_peer: tuple[str, int] | None = None
        self.key = signing_key
        self._replay: dict[tuple[int, int, int], int] = {}
        self._encoders: dict[tuple[int, int], object] = {}
        self.tlog = tlog
        self.listener_gone_until = 0.0  # wall time: nobody listens on the peer port until then

    # ------------------------------------------------------------------ sending
    def encoder(self, sysid: int, compid: int):
        """The MAVLink encoder that sends as (sysid, compid), with its own sequence numbers."""
        key = (sysid, compid)
        if key not in self._encoders:
            mav = self.dialect.MAVLink(None, srcSystem=sysid, srcComponent=compid)
            if self.key is not None:
                sign_outgoing(mav, self.key)
            self._encoders[key] = mav
        return self._encoders[key]

    def pack(self, msg, sysid: int = OWN_SYSID, compid: int = AUTOPILOT_COMPID) -> bytes:
        return pack(msg, self.encoder(sysid, compid))

    def send(self, msg, sysid: int = OWN_SYSID, compid: int = AUTOPILOT_COMPID, sim_time_s: float = 0.0) -> None:
        self.send_bytes(self.pack(msg, sysid, compid), sim_time_s)

    @property
    def has_listener(self) -> bool:
        """False for a second after the kernel said nobody listens on the peer port (ICMP)."""
        return time.perf_counter() >= self.listener_gone_until

    def send_bytes(self, data: bytes, sim_time_s: float = 0.0, log: bool = True) -> None:
        try:
            self.sock.send(data)
        except ConnectionRefusedError:  # port unreachable: no ground station or companion there
            self.counters["no_listener"] += 1
            self.listener_gone_until = time.perf_counter() + 1.0
            return
        except OSError:
            self.counters["send_errors"] += 1
            return
        self.counters["sent"] += 1
        if self.tlog is not None and log:
            self.tlog.write(sim_time_s, data)

    # ------------------------------------------------------------------ receiving
    def poll(self, sim_time_s: float = 0.0) -> list:
        """Drain the socket (bounded); return the messages that passed every check."""
        good = []
        for data, addr in self.datagrams():
            self.counters["datagrams"] += 1
            self.reply_peer = addr
            messages, _ = self.parser.parse(data)  # the bad parts are counted by reason
            for msg in messages:
                if self._accept(msg):
                    good.append(msg)
                    if self.tlog is not None:
                        self.tlog.write(sim_time_s, bytes(msg.get_msgbuf()))
        return good

    def receive_failed(self, exc: OSError) -> None:
        if isinstance(exc, ConnectionRefusedError):  # an ICMP port-unreachable for something we sent
            self.counters["no_listener"] += 1
            self.listener_gone_until = time.perf_counter() + 1.0
        else:
            self.counters["recv_errors"] += 1

    def _accept(self, msg) -> bool:
        if self.key is not None and msg.get_type() != "HEARTBEAT" and not self._signature_ok(msg):
            return False
        self.counters["received"] += 1
        return True

    def _signature_ok(self, msg) -> bool:
        signature = check_signature(self.key, bytes(msg.get_msgbuf()))
        if signature is None:
            self.counters["unsigned"] += 1
            return False
        if not signature.valid:
            self.counters["bad_signature"] += 1
            return False
        stream = (signature.link_id, msg.get_srcSystem(), msg.get_srcComponent())
        if signature.timestamp <= self._replay.get(stream, -1):
            self.counters["replayed"] += 1
            return False
        self._replay[stream] = signature.timestamp
        return True
