"""Sending: the due streams on every link and the flight record, replies, broadcasts, relays.

Each due message is built once and the same message goes to every link it is due on,
packed per link (each link has its own sequence numbers per sysid, so a receiver's gap in
``seq`` is a lost packet). The flight record (``tlog``) hears every stream at its default
rate, listener or not, with sequence numbers of its own. A link whose peer port has no
listener (the kernel said "port unreachable") gets only the HEARTBEATs until it has one.
"""
from __future__ import annotations

from typing import Callable

from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID

from .streams import ALWAYS_SENT, DEFAULT_RATES_HZ, StreamSchedule
from .udp import UdpLink

Build = Callable[[str], tuple[object, int]]  # stream name -> (message, sysid) now


class Outbox:
    """The vehicle's way out: its links, the flight record, and the stream schedule."""

    def __init__(self, dialect, links: list[UdpLink], schedule: StreamSchedule, tlog=None):
        self.d, self.links, self.schedule, self.tlog = dialect, links, schedule, tlog
        self._tlog_encoders: dict[int, object] = {}

    def emit_due(self, now: int, t_s: float, build: Build, force: bool = False) -> None:
        """Send every stream due at tick ``now`` (``force``: every stream, e.g. the picture at t = 0)."""
        due, links, tlog = self.schedule.due, self.links, self.tlog
        listening = [link for link in links if link.has_listener]
        for stream in DEFAULT_RATES_HZ:
            targets = [link for link in (links if stream in ALWAYS_SENT else listening)
                       if due(link.name, stream, now, force)]
            record = tlog is not None and due("tlog", stream, now, force)
            if targets or record:
                msg, sysid = build(stream)
                for link in targets:
                    link.send_bytes(link.pack(msg, sysid, AUTOPILOT_COMPID), t_s, log=False)
                if record:
                    tlog.write(t_s, self._tlog_pack(msg, sysid))

    def emit_all(self, t_s: float, build: Build) -> None:
        """Every stream once on every link, outside the schedule (lockstep, waiting: a companion
        that starts after the vehicle can begin)."""
        for stream in DEFAULT_RATES_HZ:
            msg, sysid = build(stream)
            for link in self.links:
                link.send_bytes(link.pack(msg, sysid, AUTOPILOT_COMPID), t_s, log=False)

    def reply(self, link: UdpLink, messages: list, sysid: int, t_s: float) -> None:
        """Answers to a request, on the link it came from (and into the tlog)."""
        for msg in messages:
            link.send(msg, sysid, AUTOPILOT_COMPID, t_s)

    def broadcast(self, msg, sysid: int, t_s: float) -> None:
        """One message on every link (e.g. the failsafe's STATUSTEXT)."""
        for link in self.links:
            link.send(msg, sysid, AUTOPILOT_COMPID, t_s)

    def forward(self, came_on: UdpLink, msg, t_s: float) -> None:
        """Relay a received message, bytes unchanged, to every other link (as an autopilot
        routes its companion's messages to the ground station)."""
        data = bytes(msg.get_msgbuf())
        for other in self.links:
            if other is not came_on:
                other.send_bytes(data, t_s, log=False)

    def _tlog_pack(self, msg, sysid: int) -> bytes:
        if sysid not in self._tlog_encoders:
            self._tlog_encoders[sysid] = self.d.MAVLink(None, srcSystem=sysid, srcComponent=AUTOPILOT_COMPID)
        return pack(msg, self._tlog_encoders[sysid])
