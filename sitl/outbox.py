"""Sending: the due streams on every link and the flight record, replies, broadcasts, relays.

Each due message is built once and the same message goes to every link it is due on,
packed per link (each link has its own sequence numbers per sysid, so a receiver's gap in
``seq`` is a lost packet). The flight record (``tlog``) hears every stream at its default
rate, listener or not, with sequence numbers of its own. A link whose peer port has no
listener (the kernel said "port unreachable") gets only the HEARTBEATs until it has one.

A degraded link (``degraded``: link names, the companion stream under ``--link``) gets the
state streams (``streams.STATE_STREAMS``) built from what the link model lets its receiver see;
every other link, and the flight record, the true picture.
"""
from __future__ import annotations

from typing import Callable

from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID

from .streams import ALWAYS_SENT, DEFAULT_RATES_HZ, STATE_STREAMS, StreamSchedule
from .udp import UdpLink

Build = Callable[[str, bool], tuple[object, int]]  # (stream name, the degraded picture?) -> (message, sysid) now


class Outbox:
    """The vehicle's way out: its links, the flight record, and the stream schedule."""

    def __init__(self, dialect, links: list[UdpLink], schedule: StreamSchedule, tlog=None,
                 degraded: frozenset[str] = frozenset()):
        self.d, self.links, self.schedule, self.tlog = dialect, links, schedule, tlog
        self.degraded = degraded
        self._tlog_encoders: dict[int, object] = {}

    def sees_degraded(self, link_name: str, stream: str) -> bool:
        """Does ``link_name`` get ``stream`` from the degraded picture?"""
        return link_name in self.degraded and stream in STATE_STREAMS

    def emit_due(self, now: int, t_s: float, build: Build, force: bool = False) -> None:
        """Send every stream due at tick ``now`` (``force``: every stream, e.g. the picture at t = 0)."""
        due, links, tlog = self.schedule.due, self.links, self.tlog
        listening = [link for link in links if link.has_listener]
        for stream in DEFAULT_RATES_HZ:
            targets = [link for link in (links if stream in ALWAYS_SENT else listening)
                       if due(link.name, stream, now, force)]
            record = tlog is not None and due("tlog", stream, now, force)
            seen = [link for link in targets if self.sees_degraded(link.name, stream)]
            true = [link for link in targets if link not in seen]
            if true or record:
                msg, sysid = build(stream, False)
                for link in true:
                    link.send_bytes(link.pack(msg, sysid, AUTOPILOT_COMPID), t_s, log=False)
                if record:  # the flight record: the true picture
                    tlog.write(t_s, self._tlog_pack(msg, sysid))
            if seen:
                msg, sysid = build(stream, True)
                for link in seen:
                    link.send_bytes(link.pack(msg, sysid, AUTOPILOT_COMPID), t_s, log=False)

    def emit_all(self, t_s: float, build: Build) -> None:
        """Every stream once on every link, outside the schedule (lockstep, waiting: a companion
        that starts after the vehicle can begin)."""
        for stream in DEFAULT_RATES_HZ:
            built = {}
            for link in self.links:
                seen = self.sees_degraded(link.name, stream)
                if seen not in built:
                    built[seen] = build(stream, seen)
                msg, sysid = built[seen]
                link.send_bytes(link.pack(msg, sysid, AUTOPILOT_COMPID), t_s, log=False)

    def reply(self, link: UdpLink, messages: list, sysid: int, t_s: float) -> None:
        """Answers to a request, on the link it came from (and into the tlog)."""
        for msg in messages:
            link.send(msg, sysid, AUTOPILOT_COMPID, t_s)

    def broadcast(self, msg, sysid: int, t_s: float) -> None:
        """One message on every link (e.g. the failsafe's STATUSTEXT), and once into the flight record:
        the links' copies are one message, not one per link (as a stream message is recorded once)."""
        for link in self.links:
            link.send_bytes(link.pack(msg, sysid, AUTOPILOT_COMPID), t_s, log=False)
        if self.tlog is not None:
            self.tlog.write(t_s, self._tlog_pack(msg, sysid))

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
