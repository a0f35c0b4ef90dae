"""A mission plan from the companion's side: a QGC WPL 110 file read, uploaded to the vehicle, the vehicle's
plan downloaded, started and moved on -- the mission protocol as a ground station runs it
(https://mavlink.io/en/services/mission.html), over the companion's own link (``companion.link``).

The file format is QGroundControl's and MAVProxy's plain waypoint list (``wp load`` / ``wp save``)::

    QGC WPL 110
    0	0	6	16	0	400	0	0	47.25	8.40	3000	1
    ^seq ^current ^frame ^command ^p1..p4 ^lat ^lon ^alt ^autocontinue   (tab- or space-separated)

Seq 0 is the first item to fly (``sitl.plan``: home is HOME_POSITION, not item 0).
"""
from __future__ import annotations

import math
import time
from pathlib import Path
from typing import NamedTuple

from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID, OWN_SYSID
from modpilot.mavlink_defs.mission_items import KINDS, kind_of
from modpilot.mavlink_defs.modes import enum_label

WPL_HEADER = "QGC WPL 110"
TRANSFER_RETRY_S = 1.0  # a request or the count sent again after this long without an answer


class PlanFileError(ValueError):
    """A waypoint file that is not QGC WPL 110 (the line and what was expected)."""


class PlanTransferError(RuntimeError):
    """An upload or download the vehicle refused or did not answer."""


class PlanEntry(NamedTuple):
    """One item as MISSION_ITEM_INT carries it (x, y: degrees x 1e7; z: metres in ``frame``)."""

    seq: int
    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    autocontinue: int = 1

    @property
    def kind(self) -> str:
        return kind_of(self.command)

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7


def resolve_plan(given: str | Path) -> Path:
    """A plan file as given, else a shipped one (``modules/plans/``) by its checkout path or its name, with or
    without ``.waypoints`` (``modules/plans/demo.waypoints``, ``plans/demo.waypoints``, ``demo``)."""
    from modpilot.modules import MODULES_DIR

    path = Path(given).expanduser()
    if path.exists() or path.is_absolute():
        return path
    parts = path.parts[1:] if path.parts and path.parts[0] == MODULES_DIR.name else path.parts
    for candidate in (MODULES_DIR.joinpath(*parts), MODULES_DIR / "plans" / path.name):
        for found in (candidate, candidate.with_name(candidate.name + ".waypoints")):
            if found.is_file():
                return found
    return path


def read_waypoints(path: str | Path) -> list[PlanEntry]:
    """The items of a QGC WPL 110 file (a path, or a shipped plan: ``resolve_plan``), renumbered from 0 in file
    order."""
    path = resolve_plan(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        from modpilot.modules import MODULES_DIR

        shipped = ", ".join(sorted(p.stem for p in (MODULES_DIR / "plans").glob("*.waypoints")))
        raise PlanFileError(f"cannot read plan {path}: {exc.strerror or exc} (the shipped plans: {shipped})") from exc
    if not lines or lines[0].strip() != WPL_HEADER:
        raise PlanFileError(f"{path}: line 1 is {lines[0].strip()[:40] if lines else 'missing'!r}: expected "
                            f"{WPL_HEADER!r} (a QGroundControl / MAVProxy waypoint file)")
    entries = []
    for number, line in enumerate(lines[1:], start=2):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 12:
            raise PlanFileError(f"{path}: line {number} has {len(fields)} fields: expected 12 (seq, current, "
                                "frame, command, param1-4, latitude, longitude, altitude, autocontinue)")
        try:
            frame, command, autocontinue = int(fields[2]), int(fields[3]), int(fields[11])
            p1, p2, p3, p4, lat, lon, alt = (float(f) for f in fields[4:11])
        except ValueError as exc:
            raise PlanFileError(f"{path}: line {number}: {exc} (expected whole numbers for frame, command and "
                                "autocontinue, numbers for the rest)") from None
        if not all(math.isfinite(v) for v in (lat, lon, alt)):
            raise PlanFileError(f"{path}: line {number}: latitude, longitude and altitude must be numbers")
        entries.append(PlanEntry(len(entries), frame, command, p1, p2, p3, p4, int(round(lat * 1e7)),
                                 int(round(lon * 1e7)), alt, autocontinue))
    if not entries:
        raise PlanFileError(f"{path}: no items after the {WPL_HEADER!r} line")
    return entries


def _answer(link, kinds: tuple[str, ...], deadline: float, resend) -> object | None:
    """The next of the vehicle's mission answers of ``kinds`` (``link.mission_inbox``), resending every
    TRANSFER_RETRY_S; None at the deadline."""
    next_send = 0.0
    while True:
        while link.mission_inbox:
            msg = link.mission_inbox.popleft()
            if msg.get_type() in kinds:
                return msg
        now = time.monotonic()
        if now >= deadline:
            return None
        if now >= next_send:
            resend()
            next_send = now + TRANSFER_RETRY_S
        link.poll(min(0.05, deadline - now))


def upload(link, entries: list[PlanEntry], timeout_s: float = 10.0) -> None:
    """Upload ``entries`` (the vehicle asks for each; it replaces its plan only when all are in and accepted);
    :class:`PlanTransferError` with the vehicle's MISSION_ACK result when it refuses one."""
    d = link.d
    plan = d.MAV_MISSION_TYPE_MISSION
    link.mission_inbox.clear()
    deadline = time.monotonic() + timeout_s
    count = d.MAVLink_mission_count_message(OWN_SYSID, AUTOPILOT_COMPID, len(entries), plan)
    answer = _answer(link, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), deadline,
                     lambda: link._send(count))
    seq = None  # the last item sent
    while answer is not None and answer.get_type() != "MISSION_ACK":
        seq = answer.seq
        if not 0 <= seq < len(entries):
            raise PlanTransferError(f"the vehicle asked for item {seq} of a plan of {len(entries)}")
        e = entries[seq]
        item = d.MAVLink_mission_item_int_message(OWN_SYSID, AUTOPILOT_COMPID, seq, e.frame, e.command, 0,
                                                  e.autocontinue, e.param1, e.param2, e.param3, e.param4, e.x, e.y,
                                                  e.z, plan)
        link._send(item)
        answer = _answer(link, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), deadline, lambda: None)
    if answer is None:
        raise PlanTransferError(f"the vehicle did not finish the upload of {len(entries)} items within "
                                f"{timeout_s:g} s (its plan is unchanged)")
    if answer.type != d.MAV_MISSION_ACCEPTED:
        where = "" if seq is None else f" at item {seq} ({entries[seq].kind}" + (
            f", command {entries[seq].command})" if entries[seq].command in KINDS else ")")
        raise PlanTransferError(f"the vehicle refused the plan{where}: MISSION_ACK "
                                f"{enum_label(d, 'MAV_MISSION_RESULT', answer.type).upper()} (its plan is unchanged)")


def download(link, timeout_s: float = 10.0) -> list[PlanEntry]:
    """The vehicle's plan, item by item (MISSION_REQUEST_LIST, MISSION_REQUEST_INT 0..n-1, MISSION_ACK)."""
    d = link.d
    plan = d.MAV_MISSION_TYPE_MISSION
    link.mission_inbox.clear()
    deadline = time.monotonic() + timeout_s
    request = d.MAVLink_mission_request_list_message(OWN_SYSID, AUTOPILOT_COMPID, plan)
    count = _answer(link, ("MISSION_COUNT",), deadline, lambda: link._send(request))
    if count is None:
        raise PlanTransferError(f"the vehicle did not answer MISSION_REQUEST_LIST within {timeout_s:g} s")
    entries = []
    for seq in range(count.count):
        ask = d.MAVLink_mission_request_int_message(OWN_SYSID, AUTOPILOT_COMPID, seq, plan)
        item = _answer(link, ("MISSION_ITEM_INT",), deadline, lambda ask=ask: link._send(ask))
        while item is not None and item.seq != seq:
            item = _answer(link, ("MISSION_ITEM_INT",), deadline, lambda ask=ask: link._send(ask))
        if item is None:
            raise PlanTransferError(f"the vehicle did not send item {seq} of {count.count} within {timeout_s:g} s")
        entries.append(PlanEntry(item.seq, item.frame, item.command, item.param1, item.param2, item.param3,
                                 item.param4, item.x, item.y, item.z, item.autocontinue))
    link._send(d.MAVLink_mission_ack_message(OWN_SYSID, AUTOPILOT_COMPID, d.MAV_MISSION_ACCEPTED, plan))
    return entries


def start(link, timeout_s: float = 3.0) -> int | None:
    """MAV_CMD_MISSION_START (the plan from its first item, the vehicle in AUTO): the COMMAND_ACK's result, or
    None without one."""
    d = link.d
    command = d.MAV_CMD_MISSION_START
    link.acks.pop(command, None)
    deadline, next_send = time.monotonic() + timeout_s, 0.0
    while command not in link.acks:
        now = time.monotonic()
        if now >= deadline:
            return None
        if now >= next_send:
            link._send(d.MAVLink_command_long_message(OWN_SYSID, AUTOPILOT_COMPID, command, 0, 0, 0, 0, 0, 0, 0, 0))
            next_send = now + TRANSFER_RETRY_S
        link.poll(min(0.05, deadline - now))
    return link.acks[command]


def move_on(link, seq: int) -> None:
    """MISSION_SET_CURRENT ``seq``: from the control sender while a follow flies, the follow held."""
    link._send(link.d.MAVLink_mission_set_current_message(OWN_SYSID, AUTOPILOT_COMPID, seq))


__all__ = ["KINDS", "PlanEntry", "PlanFileError", "PlanTransferError", "WPL_HEADER", "download", "move_on",
           "read_waypoints", "resolve_plan", "start", "upload"]
