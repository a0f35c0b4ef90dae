"""The mission protocol (https://mavlink.io/en/services/mission.html) of one system, as ArduPlane and PX4
answer it.

The own-ship stores one plan (``mission_type`` MISSION, up to ``sitl.plan.MAX_ITEMS`` items, each
checked by ``sitl.plan.check_item``); geofences and rally points are not stored. The target (sysid 2)
stores nothing (``stores=False``: every upload MAV_MISSION_DENIED).

* Upload: MISSION_COUNT -> MISSION_REQUEST_INT 0, 1, ... each answered by MISSION_ITEM_INT (or the
  float MISSION_ITEM) -> MISSION_ACK. The new plan replaces the stored one only when its last item is in
  and every item was accepted: an item that cannot be flown ends the upload with its MISSION_ACK
  (MAV_MISSION_UNSUPPORTED, _UNSUPPORTED_FRAME, _INVALID_PARAMn), an upload that stops (no item for
  ``RETRY_S`` after ``RETRIES`` requests sent again) with MAV_MISSION_OPERATION_CANCELLED -- the stored plan
  stays as it was in either case. An item not asked for is answered by asking again for the one awaited.
  MISSION_COUNT 0 clears the plan; more than MAX_ITEMS: MAV_MISSION_NO_SPACE; an upload while another
  partner's is under way: MAV_MISSION_DENIED to the newcomer; geofence / rally uploads
  MAV_MISSION_UNSUPPORTED.
* Download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST_INT (MISSION_REQUEST) seq ->
  MISSION_ITEM_INT (MISSION_ITEM) with ``current`` set on the item in flight, a seq out of range
  MISSION_ACK MAV_MISSION_INVALID_SEQUENCE; the ground station's closing MISSION_ACK -> nothing.
* MISSION_CLEAR_ALL -> MISSION_ACK ACCEPTED (MAV_MISSION_DENIED while the vehicle flies the plan in AUTO:
  leave AUTO first).
* MISSION_WRITE_PARTIAL_LIST, MISSION_REQUEST_PARTIAL_LIST -> MISSION_ACK MAV_MISSION_UNSUPPORTED (a plan
  is uploaded and downloaded whole).
* MISSION_SET_CURRENT seq -> MISSION_CURRENT (the plan flies from seq on); out of range: MISSION_CURRENT as it
  stands and a STATUSTEXT. While a follow is in flight, the control sender's MISSION_SET_CURRENT of the next
  seq says the follow held: MISSION_ITEM_REACHED of the follow, to every link.

MISSION_CURRENT (seq, total = the number of items or UINT16_MAX with none, ``mission_state``,
``mission_mode`` 1 in AUTO, 2 otherwise) is streamed at 1 Hz and sent to every link when it changes;
MISSION_ITEM_REACHED to every link as each item is reached (``sitl.plan.PlanProgress``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

from ..plan import MAX_ITEMS, PlanItem, PlanProgress, check_item, item_from_float, item_from_int

UINT16_MAX = 65535
RETRY_S = 1.5  # an upload's MISSION_REQUEST_INT is sent again after this long without the item (wall time)
RETRIES = 4  # sent again at most this many times; then the upload is cancelled


@dataclass
class _Upload:
    partner: tuple[int, int]  # (sysid, compid) of the ground station uploading
    count: int
    via: object  # the link it came on
    items: list[PlanItem] = field(default_factory=list)
    sent_s: float = 0.0
    retries: int = 0


class MissionService:
    """The mission store and protocol of one system. ``home``: (lat, lon, alt AMSL); ``broadcast(msgs)``
    sends to every link; ``in_auto()``: whether the vehicle flies its plan now; ``clock``: wall seconds."""

    def __init__(self, dialect, home: tuple[float, float, float], *, stores: bool = True,
                 broadcast: Callable[[list], None] | None = None, in_auto: Callable[[], bool] = lambda: False,
                 is_control_sender: Callable[[object], bool] = lambda msg: False,
                 clock: Callable[[], float] = time.monotonic):
        self.d, self.home, self.stores = dialect, home, stores
        self.broadcast = broadcast or (lambda msgs: None)
        self.in_auto, self.is_control_sender, self.clock = in_auto, is_control_sender, clock
        self.progress = PlanProgress((), home)
        self.upload: _Upload | None = None
        self.changes = 0  # plans stored (a new one, or cleared)

    # ------------------------------------------------------------------ the plan
    @property
    def items(self) -> tuple[PlanItem, ...]:
        return self.progress.items

    def mission_state(self) -> int:
        d, p = self.d, self.progress
        if not p.items:
            return d.MISSION_STATE_NO_MISSION
        if p.complete:
            return d.MISSION_STATE_COMPLETE
        if p.active:
            return d.MISSION_STATE_ACTIVE
        return d.MISSION_STATE_PAUSED if p.started else d.MISSION_STATE_NOT_STARTED

    def current_message(self):
        """MISSION_CURRENT now: on completion seq == total, as the spec asks."""
        p = self.progress
        total = len(p.items) if p.items else UINT16_MAX
        seq = len(p.items) if p.complete else (p.current if p.items else 0)
        # mission_mode: 1 in a mode that flies the plan (AUTO), 2 suspended (any other)
        return self.d.MAVLink_mission_current_message(seq, total, self.mission_state(), 1 if self.in_auto() else 2)

    def _store(self, items: list[PlanItem]) -> None:
        self.progress = PlanProgress(tuple(items), self.home)
        self.changes += 1
        self.broadcast([self.current_message()])

    def reached(self, seqs: list[int]) -> None:
        """Items reached (``PlanProgress``): MISSION_ITEM_REACHED each, then MISSION_CURRENT, to every link."""
        if seqs:
            self.broadcast([self.d.MAVLink_mission_item_reached_message(s) for s in seqs] + [self.current_message()])

    # ------------------------------------------------------------------ requests
    def handle(self, msg, via=None) -> list | None:
        """The replies to ``msg`` (which came on link ``via``); None when it is not a mission-protocol message."""
        handler = self._handlers.get(msg.get_type())
        return None if handler is None else handler(self, msg, via)

    def poll(self) -> list[tuple[object, list]]:
        """(link, messages) due now: an upload's request sent again, or its cancellation."""
        up = self.upload
        if up is None or self.clock() - up.sent_s < RETRY_S:
            return []
        if up.retries >= RETRIES:
            self.upload = None
            return [(up.via, [self._ack_to(up.partner, self.d.MAV_MISSION_OPERATION_CANCELLED)])]
        up.retries += 1
        return [(up.via, [self._request(up)])]

    def _ack_to(self, partner: tuple[int, int], result: int, mission_type: int | None = None):
        return self.d.MAVLink_mission_ack_message(partner[0], partner[1], result, self.d.MAV_MISSION_TYPE_MISSION
                                                  if mission_type is None else mission_type)

    def _ack(self, msg, result: int) -> list:
        # MISSION_ACK.target_*: the requester; mission_type echoed (absent on MAVLink 1: missions)
        return [self._ack_to(_partner(msg), result, getattr(msg, "mission_type", self.d.MAV_MISSION_TYPE_MISSION))]

    def _request(self, up: _Upload):
        up.sent_s = self.clock()
        return self.d.MAVLink_mission_request_int_message(up.partner[0], up.partner[1], len(up.items),
                                                          self.d.MAV_MISSION_TYPE_MISSION)

    def _is_plan(self, msg) -> bool:
        return getattr(msg, "mission_type", self.d.MAV_MISSION_TYPE_MISSION) == self.d.MAV_MISSION_TYPE_MISSION

    def on_request_list(self, msg, via) -> list:
        count = len(self.items) if self._is_plan(msg) else 0
        return [self.d.MAVLink_mission_count_message(*_partner(msg), count, msg.mission_type)]

    def on_count(self, msg, via) -> list:
        d = self.d
        if not self.stores:  # an empty plan is what it holds; anything more it takes from nobody
            return self._ack(msg, d.MAV_MISSION_ACCEPTED if msg.count == 0 else d.MAV_MISSION_DENIED)
        if not self._is_plan(msg):
            return self._ack(msg, d.MAV_MISSION_UNSUPPORTED)
        if self.upload is not None and self.upload.partner != _partner(msg):
            return self._ack(msg, d.MAV_MISSION_DENIED)  # another ground station is uploading
        if msg.count > MAX_ITEMS:
            return self._ack(msg, d.MAV_MISSION_NO_SPACE)
        if msg.count == 0:
            return self.on_clear_all(msg, via)
        self.upload = _Upload(_partner(msg), msg.count, via)
        return [self._request(self.upload)]

    def on_item(self, msg, via) -> list:
        d, up = self.d, self.upload
        if up is None or up.partner != _partner(msg) or not self._is_plan(msg):
            return self._ack(msg, d.MAV_MISSION_DENIED)  # no upload of this partner's is under way
        if msg.seq != len(up.items):
            return [self._request(up)]  # not the one awaited (a repeat, or one ahead): ask again
        item = item_from_int(msg) if msg.get_type() == "MISSION_ITEM_INT" else item_from_float(msg)
        result = check_item(item, self.home[2])
        if result != d.MAV_MISSION_ACCEPTED:
            self.upload = None  # the stored plan stays as it was
            return self._ack(msg, result)
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            return [self._request(up)]
        self.upload = None
        self._store(up.items)
        return self._ack(msg, d.MAV_MISSION_ACCEPTED)

    def on_partial(self, msg, via) -> list:
        return self._ack(msg, self.d.MAV_MISSION_UNSUPPORTED)

    def on_request_item(self, msg, via) -> list:
        d = self.d
        if not self._is_plan(msg) or not 0 <= msg.seq < len(self.items):
            return self._ack(msg, d.MAV_MISSION_INVALID_SEQUENCE)
        i = self.items[msg.seq]
        current = int(msg.seq == self.progress.current)
        if msg.get_type() == "MISSION_REQUEST_INT":
            return [d.MAVLink_mission_item_int_message(*_partner(msg), msg.seq, i.frame, i.command, current,
                                                       i.autocontinue, i.param1, i.param2, i.param3, i.param4, i.x,
                                                       i.y, i.z, d.MAV_MISSION_TYPE_MISSION)]
        return [d.MAVLink_mission_item_message(*_partner(msg), msg.seq, i.frame, i.command, current, i.autocontinue,
                                               i.param1, i.param2, i.param3, i.param4, i.lat_deg, i.lon_deg, i.z,
                                               d.MAV_MISSION_TYPE_MISSION)]

    def on_clear_all(self, msg, via) -> list:
        d = self.d
        if not self.stores or getattr(msg, "mission_type", d.MAV_MISSION_TYPE_MISSION) not in (
                d.MAV_MISSION_TYPE_MISSION, d.MAV_MISSION_TYPE_ALL):
            return self._ack(msg, d.MAV_MISSION_ACCEPTED)  # nothing stored of that kind: empty, as asked
        if self.in_auto() and self.items:
            return self._ack(msg, d.MAV_MISSION_DENIED)  # flying it: leave AUTO first
        if self.items:
            self._store([])
        return self._ack(msg, d.MAV_MISSION_ACCEPTED)

    def on_set_current(self, msg, via) -> list:
        seq, p = msg.seq, self.progress
        if not 0 <= seq < len(p.items):
            return [self.current_message(), self._text(f"Mission item {seq} does not exist ({len(p.items)} "
                                                       "items): current item unchanged")]
        if (p.items[p.current].command == self.d.MAV_CMD_DO_FOLLOW and seq == p.current + 1 and not p.complete
                and self.is_control_sender(msg)):
            self.reached(p.follow_done())  # the companion says the follow held
            return []
        p.set_current(seq)
        self.broadcast([self.current_message()])
        return []

    def set_current(self, seq: int) -> bool:
        """MAV_CMD_DO_SET_MISSION_CURRENT / MISSION_START's first item: False when ``seq`` is no item."""
        if not 0 <= seq < len(self.items):
            return False
        self.progress.set_current(seq)
        self.broadcast([self.current_message()])
        return True

    def on_ack(self, msg, via) -> list:
        return []  # a ground station closing a download

    def _text(self, text: str):
        return self.d.MAVLink_statustext_message(self.d.MAV_SEVERITY_WARNING, text.encode()[:50])

    _handlers = {
        "MISSION_REQUEST_LIST": on_request_list,
        "MISSION_COUNT": on_count,
        "MISSION_ITEM": on_item,
        "MISSION_ITEM_INT": on_item,
        "MISSION_WRITE_PARTIAL_LIST": on_partial,
        "MISSION_REQUEST": on_request_item,
        "MISSION_REQUEST_INT": on_request_item,
        "MISSION_REQUEST_PARTIAL_LIST": on_partial,
        "MISSION_CLEAR_ALL": on_clear_all,
        "MISSION_SET_CURRENT": on_set_current,
        "MISSION_ACK": on_ack,
    }
    MESSAGES = frozenset(_handlers)


def _partner(msg) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()
