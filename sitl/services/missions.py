"""The mission protocol of a vehicle that stores no mission, geofence or rally point.

The companion flies the vehicle (MANUAL_CONTROL); nothing on board executes mission
items. A ground station that connects still runs the protocol (QGroundControl downloads
the mission after the parameters, and geofence and rally points when AUTOPILOT_VERSION
claims them), so every request gets the spec's answer for an empty store:

* MISSION_REQUEST_LIST -> MISSION_COUNT 0, same ``mission_type`` (missions, fences, rally).
* MISSION_COUNT (an upload) -> MISSION_ACK: ``count`` 0 (an empty plan) MAV_MISSION_ACCEPTED;
  any items MAV_MISSION_DENIED ("not accepting any mission commands from this communication
  partner": the vehicle takes no mission from anyone; MAV_MISSION_UNSUPPORTED is about one
  item's command and MAV_MISSION_NO_SPACE would invite a shorter upload).
* MISSION_ITEM(_INT), MISSION_WRITE_PARTIAL_LIST (no upload under way) -> MISSION_ACK DENIED.
* MISSION_REQUEST(_INT), MISSION_REQUEST_PARTIAL_LIST -> MISSION_ACK
  MAV_MISSION_INVALID_SEQUENCE (there is no item of any number).
* MISSION_CLEAR_ALL -> MISSION_ACK MAV_MISSION_ACCEPTED (the store is empty, as asked).
* MISSION_SET_CURRENT -> MISSION_CURRENT as it stands: seq 0, total UINT16_MAX ("no mission
  on the vehicle"), mission_state MISSION_STATE_NO_MISSION.
* MISSION_ACK (the ground station closing a download) -> nothing.
"""
from __future__ import annotations

UINT16_MAX = 65535


class MissionService:
    """Empty-store answers for one system; each handler returns the replies to send back."""

    def __init__(self, dialect):
        self.d = dialect

    def handle(self, msg) -> list | None:
        """The replies to ``msg``; None when it is not a mission-protocol message."""
        handler = self._handlers.get(msg.get_type())
        return None if handler is None else handler(self, msg)

    def _ack(self, msg, result: int) -> list:
        # MISSION_ACK.target_*: the requester; mission_type echoed (absent on MAVLink 1: missions)
        return [self.d.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), result,
                                                   getattr(msg, "mission_type", self.d.MAV_MISSION_TYPE_MISSION))]

    def on_request_list(self, msg) -> list:
        return [self.d.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                     msg.mission_type)]

    def on_count(self, msg) -> list:
        return self._ack(msg, self.d.MAV_MISSION_ACCEPTED if msg.count == 0 else self.d.MAV_MISSION_DENIED)

    def on_unsolicited_upload(self, msg) -> list:
        return self._ack(msg, self.d.MAV_MISSION_DENIED)

    def on_request_item(self, msg) -> list:
        return self._ack(msg, self.d.MAV_MISSION_INVALID_SEQUENCE)

    def on_clear_all(self, msg) -> list:
        return self._ack(msg, self.d.MAV_MISSION_ACCEPTED)

    def on_set_current(self, msg) -> list:
        return [self.d.MAVLink_mission_current_message(0, UINT16_MAX, self.d.MISSION_STATE_NO_MISSION, 0)]

    def on_ack(self, msg) -> list:
        return []

    _handlers = {
        "MISSION_REQUEST_LIST": on_request_list,
        "MISSION_COUNT": on_count,
        "MISSION_ITEM": on_unsolicited_upload,
        "MISSION_ITEM_INT": on_unsolicited_upload,
        "MISSION_WRITE_PARTIAL_LIST": on_unsolicited_upload,
        "MISSION_REQUEST": on_request_item,
        "MISSION_REQUEST_INT": on_request_item,
        "MISSION_REQUEST_PARTIAL_LIST": on_request_item,
        "MISSION_CLEAR_ALL": on_clear_all,
        "MISSION_SET_CURRENT": on_set_current,
        "MISSION_ACK": on_ack,
    }
    MESSAGES = frozenset(_handlers)
