"""One MAVLink-over-UDP socket, opened the same way by every side that speaks on the wire.

:class:`UdpEndpoint` binds (loopback, ``127.0.0.1``, unless told otherwise; port 0: any free
port), asks for a 1 MiB receive buffer (room for bursts while a loop is busy; best effort: the
kernel may cap it), goes non-blocking, and parses each datagram on its own
(``framing.DatagramParser``: a bad frame is one bad datagram, counted by reason). A port that
another process holds raises ``port_holder.PortInUse`` naming the holder and what the port is for.
:meth:`UdpEndpoint.datagrams` drains what arrived, at most ``MAX_DATAGRAMS_PER_POLL`` per call,
so a flood cannot hold a loop.

Used by the SITL's two links (``sitl.udp.UdpLink``, connected to its peer), the companion's link
to its vehicle (``companion.link``) and the ground station (``modpilot.monitor``).
"""
from __future__ import annotations

import errno
import select
import socket
from collections import Counter

from .framing import DatagramParser
from .port_holder import PortInUse, describe_holder

LOOPBACK = "127.0.0.1"
RECEIVE_BUFFER_BYTES = 1 << 20
MAX_DATAGRAMS_PER_POLL = 2000
MAX_DATAGRAM_BYTES = 65535


class UdpEndpoint:
    """A bound, non-blocking MAVLink UDP socket and its per-datagram parser.

    ``peer``: connect to it (only its datagrams arrive; the kernel reports "port unreachable"
    for what is sent there when nobody listens). ``in_use``: the end of the :class:`PortInUse`
    message when the port is held (what the port is for, what to do); without it the bind's
    ``OSError`` is raised as it is. ``counters``: where the parser counts bad parts by reason.
    """

    def __init__(self, dialect, host: str = LOOPBACK, port: int = 0, *, peer: tuple[str, int] | None = None,
                 in_use: str | None = None, counters: Counter | None = None):
        self.host = host
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
            try:
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
            except OSError:
                pass
            if peer is not None:
                self.sock.connect(peer)
        except OSError as exc:
            self.sock.close()
            if in_use is not None and exc.errno == errno.EADDRINUSE:
                raise PortInUse(f"{describe_holder(host, port, 'udp')}: {in_use}") from None
            raise
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.parser = DatagramParser(dialect, counters)

    def fileno(self) -> int:
        return self.sock.fileno()

    def wait(self, timeout_s: float) -> bool:
        """Sleep until a datagram is there or ``timeout_s`` has passed; False if a signal ended it."""
        try:
            select.select([self.sock], [], [], timeout_s)
        except InterruptedError:
            return False
        return True

    def datagrams(self, until=None):
        """Yield ``(data, address)`` of what arrived, at most ``MAX_DATAGRAMS_PER_POLL``; ``until()``
        true stops early. An error instead of a datagram goes to :meth:`receive_failed`."""
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            if until is not None and until():
                return
            try:
                data, address = self.sock.recvfrom(MAX_DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self.receive_failed(exc)
                continue
            yield data, address

    def receive_failed(self, exc: OSError) -> None:
        """An error where a datagram was expected (e.g. the ICMP "port unreachable" of something
        sent): the drain goes on. A subclass counts them."""

    def sendto(self, data: bytes, address: tuple[str, int]) -> None:
        self.sock.sendto(data, address)

    def close(self) -> None:
        self.sock.close()


__all__ = ["LOOPBACK", "MAX_DATAGRAMS_PER_POLL", "RECEIVE_BUFFER_BYTES", "UdpEndpoint"]
