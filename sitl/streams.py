"""The stream schedule: which telemetry message is due on which link, in whole ticks.

Every link (``gcs``, ``companion``, and the flight record ``tlog``) has its own interval
per stream, counted in ticks of sim time (1/40 s in real time, one control period in
lockstep): no float drift, and in lockstep a message due at the end of a control period is
always sent before the vehicle waits again. A link's rates change with
MAV_CMD_SET_MESSAGE_INTERVAL (per message) or REQUEST_DATA_STREAM (per group); the other
links keep theirs.

Stream names are MAVLink message names; ``TARGET_`` names the target's (sysid 2) own
messages on the same links.
"""
from __future__ import annotations

# Default stream rates in Hz (sim time), the same on every link.
DEFAULT_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "SYSTEM_TIME": 1.0, "HOME_POSITION": 0.2,
    "GPS_RAW_INT": 5.0, "GLOBAL_POSITION_INT": 10.0, "LOCAL_POSITION_NED": 10.0,
    "ATTITUDE": 20.0, "VFR_HUD": 5.0, "ADSB_VEHICLE": 2.0,
    "MISSION_CURRENT": 1.0,  # the plan's progress (sitl.services.missions), as ArduPilot and PX4 stream it
    "TARGET_HEARTBEAT": 1.0, "TARGET_GLOBAL_POSITION_INT": 10.0, "TARGET_ATTITUDE": 10.0,
}
TARGET_PREFIX = "TARGET_"
# The streams built from an aircraft's state: what a degraded link (``sitl.link_model``, ``--link``)
# changes on the companion stream. HEARTBEAT, SYS_STATUS, SYSTEM_TIME and HOME_POSITION are the
# vehicle's own and stay as they are.
STATE_STREAMS = frozenset({"GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "GPS_RAW_INT", "ATTITUDE", "VFR_HUD",
                           "ADSB_VEHICLE", "TARGET_GLOBAL_POSITION_INT", "TARGET_ATTITUDE"})
# Sent to every link, listener or not: a ground station that starts later finds the vehicle.
ALWAYS_SENT = frozenset({"HEARTBEAT", "TARGET_HEARTBEAT"})

# REQUEST_DATA_STREAM (deprecated, still sent by MAVProxy): req_stream_id -> our streams.
# MAV_DATA_STREAM_ALL (0) means every own-ship stream but HEARTBEAT.
DATA_STREAMS: dict[str, tuple[str, ...]] = {
    "MAV_DATA_STREAM_RAW_SENSORS": ("SYS_STATUS", "GPS_RAW_INT"),
    "MAV_DATA_STREAM_EXTENDED_STATUS": ("SYS_STATUS", "GPS_RAW_INT", "MISSION_CURRENT"),  # ArduPilot's group
    "MAV_DATA_STREAM_POSITION": ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    "MAV_DATA_STREAM_EXTRA1": ("ATTITUDE",),
    "MAV_DATA_STREAM_EXTRA2": ("VFR_HUD",),
    "MAV_DATA_STREAM_EXTRA3": ("SYSTEM_TIME", "HOME_POSITION"),
}


def stream_ids(dialect) -> dict[tuple[int, bool], str]:
    """(message id, of the target?) -> stream name, for the streams the dialect defines."""
    table = {}
    for stream in DEFAULT_RATES_HZ:
        is_target = stream.startswith(TARGET_PREFIX)
        table[(getattr(dialect, "MAVLINK_MSG_ID_" + stream.removeprefix(TARGET_PREFIX)), is_target)] = stream
    return table


class StreamSchedule:
    """Per-link stream intervals (ticks; None = off) and the tick each stream is next due."""

    def __init__(self, tick_s: float, link_names: list[str], dialect):
        self.tick_s = tick_s
        self.default_ticks = {k: self.ticks_of(1.0 / hz) for k, hz in DEFAULT_RATES_HZ.items()}
        self.intervals: dict[str, dict[str, int | None]] = {n: dict(self.default_ticks) for n in link_names}
        self.next_due: dict[str, dict[str, int]] = {n: dict.fromkeys(DEFAULT_RATES_HZ, 0) for n in link_names}
        self.data_streams = {getattr(dialect, name): streams for name, streams in DATA_STREAMS.items()}
        self.all_streams_id = dialect.MAV_DATA_STREAM_ALL

    def ticks_of(self, interval_s: float) -> int:
        """An interval in whole ticks, at least one (faster streams send once per tick)."""
        return max(1, round(interval_s / self.tick_s))

    def due(self, name: str, stream: str, now: int, force: bool = False) -> bool:
        """Is ``stream`` due on link ``name`` at tick ``now``? If so, schedule its next time."""
        interval = self.intervals[name][stream]
        due = self.next_due[name]
        if interval is None or (now < due[stream] and not force):
            return False
        due[stream] = max(due[stream] + interval, now + 1)
        return True

    def set_interval_us(self, name: str, stream: str, interval_us: float, now: int) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL param2: -1 off, 0 the default rate, > 0 microseconds
        (rounded to whole ticks). False for any other value. The stream restarts at ``now``."""
        if interval_us == -1:
            self.intervals[name][stream] = None
        elif interval_us == 0:
            self.intervals[name][stream] = self.default_ticks[stream]
        elif interval_us > 0:
            self.intervals[name][stream] = self.ticks_of(interval_us / 1e6)
        else:
            return False
        self.next_due[name][stream] = now
        return True

    def interval_us(self, name: str, stream: str) -> int:
        """MESSAGE_INTERVAL.interval_us of ``stream`` on link ``name``: -1 when off."""
        ticks = self.intervals[name][stream]
        return -1 if ticks is None else int(round(ticks * self.tick_s * 1e6))

    def request_data_stream(self, name: str, req_stream_id: int, rate_hz: float, start: bool, now: int) -> int:
        """REQUEST_DATA_STREAM: start (at ``rate_hz``; <= 0: the default) or stop a group of
        own-ship streams on link ``name``. Returns how many streams it changed."""
        if req_stream_id == self.all_streams_id:
            streams = [s for s in DEFAULT_RATES_HZ if not s.startswith(TARGET_PREFIX) and s != "HEARTBEAT"]
        else:
            streams = self.data_streams.get(req_stream_id, ())
        for stream in streams:
            self.intervals[name][stream] = (None if not start else self.default_ticks[stream] if rate_hz <= 0
                                            else self.ticks_of(1.0 / rate_hz))
            self.next_due[name][stream] = now
        return len(streams)
