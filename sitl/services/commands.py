"""The command protocol (COMMAND_LONG / COMMAND_INT) of one system: the own-ship or the target.

Each command is answered with COMMAND_ACK; a command that asks for a message sends it
first, then the ACK (as PX4 does; QGroundControl and MAVSDK take either order).

* MAV_CMD_SET_MESSAGE_INTERVAL (param1 id, param2 us): ACCEPTED for a stream of this system,
  DENIED for an interval below -1, UNSUPPORTED for a message it does not stream.
* MAV_CMD_GET_MESSAGE_INTERVAL (param1 id): MESSAGE_INTERVAL (-1 off, 0 not available), ACCEPTED.
* MAV_CMD_REQUEST_MESSAGE (param1 id): the message once, ACCEPTED; UNSUPPORTED for one we do
  not have (e.g. COMPONENT_METADATA, COMPONENT_INFORMATION, AVAILABLE_MODES).
* MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, MAV_CMD_REQUEST_PROTOCOL_VERSION,
  MAV_CMD_GET_HOME_POSITION (deprecated forms of the above): AUTOPILOT_VERSION,
  PROTOCOL_VERSION, HOME_POSITION where this system has them, else UNSUPPORTED.
* MAV_CMD_DO_SET_MODE (param1 base_mode with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 custom_mode):
  what the system's ``set_mode`` answers (the own-ship: ACCEPTED, or DENIED for a mode it does not
  fly); a system without modes (the target): UNSUPPORTED.
* MAV_CMD_MISSION_START (param1 the first item), MAV_CMD_DO_SET_MISSION_CURRENT (param1 seq): the own-ship's
  plan (``sitl.vehicle``, ``sitl.services.missions``): ACCEPTED, or DENIED with no plan / no such item.
* anything else: UNSUPPORTED.
"""
from __future__ import annotations

from typing import Callable

from ..streams import StreamSchedule
from .protocol_version import MSG_ID as PROTOCOL_VERSION_ID


class CommandService:
    """Commands for one system. ``streams``: message id -> this system's stream name;
    ``build(stream, link)`` builds a stream's current message for ``link`` (a degraded link's own picture); ``once``: message id -> builder of
    a message sent only on request (AUTOPILOT_VERSION, PROTOCOL_VERSION); ``set_mode(base_mode,
    custom_mode)`` selects a flight mode and returns the MAV_RESULT (None: no modes); ``more``: command ->
    handler ``(link, msg, now) -> (replies, MAV_RESULT)`` of the system's own commands."""

    def __init__(self, dialect, schedule: StreamSchedule, streams: dict[int, str], build: Callable[[str, str], object],
                 once: dict[int, Callable[[], object]] | None = None,
                 set_mode: Callable[[float, float], int] | None = None,
                 more: dict[int, Callable] | None = None):
        d = self.d = dialect
        self.schedule, self.streams, self.build = schedule, streams, build
        self.once = dict(once or {})
        self._handlers = {
            d.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_interval,
            d.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_interval,
            d.MAV_CMD_REQUEST_MESSAGE: lambda link, msg, now: self._message(int(msg.param1), link),
            # the deprecated one-message requests, as MAV_CMD_REQUEST_MESSAGE of their message
            d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
                lambda link, msg, now: self._message(d.MAVLINK_MSG_ID_AUTOPILOT_VERSION, link),
            d.MAV_CMD_REQUEST_PROTOCOL_VERSION: lambda link, msg, now: self._message(PROTOCOL_VERSION_ID, link),
            d.MAV_CMD_GET_HOME_POSITION: lambda link, msg, now: self._message(d.MAVLINK_MSG_ID_HOME_POSITION, link),
        }
        if set_mode is not None:  # param1: base_mode (MAV_MODE_FLAG), param2: custom_mode
            self._handlers[d.MAV_CMD_DO_SET_MODE] = lambda link, msg, now: ([], set_mode(msg.param1, msg.param2))
        self._handlers.update(more or {})  # the system's own: (link, msg, now) -> (replies, MAV_RESULT)

    def handle(self, link: str, msg, now: int) -> list:
        """The replies to COMMAND_LONG / COMMAND_INT ``msg`` that came on ``link`` at tick ``now``,
        the COMMAND_ACK last (addressed to the sender)."""
        handler = self._handlers.get(msg.command)
        replies, result = handler(link, msg, now) if handler else ([], self.d.MAV_RESULT_UNSUPPORTED)
        replies.append(self.d.MAVLink_command_ack_message(msg.command, result, 0, 0, msg.get_srcSystem(),
                                                          msg.get_srcComponent()))
        return replies

    def _set_interval(self, link: str, msg, now: int) -> tuple[list, int]:
        stream = self.streams.get(int(msg.param1))
        if stream is None:
            return [], self.d.MAV_RESULT_UNSUPPORTED
        ok = self.schedule.set_interval_us(link, stream, msg.param2, now)
        return [], self.d.MAV_RESULT_ACCEPTED if ok else self.d.MAV_RESULT_DENIED

    def _get_interval(self, link: str, msg, now: int) -> tuple[list, int]:
        msg_id = int(msg.param1)
        stream = self.streams.get(msg_id)
        interval_us = 0 if stream is None else self.schedule.interval_us(link, stream)  # 0: not available
        return [self.d.MAVLink_message_interval_message(msg_id, interval_us)], self.d.MAV_RESULT_ACCEPTED

    def _message(self, msg_id: int, link: str) -> tuple[list, int]:
        if msg_id in self.once:
            return [self.once[msg_id]()], self.d.MAV_RESULT_ACCEPTED
        stream = self.streams.get(msg_id)
        if stream is None:
            return [], self.d.MAV_RESULT_UNSUPPORTED
        return [self.build(stream, link)], self.d.MAV_RESULT_ACCEPTED
