"""Mission status over Eclipse zenoh: periodic status, events, a liveliness token, a queryable.

Keys (no leading slash): ``modpilot/<vehicle>/mission/status`` (JSON, periodic, and a
queryable answering with the latest), ``modpilot/<vehicle>/mission/events`` (JSON, on
change), liveliness ``modpilot/<vehicle>/companion``. The session defaults to peer mode,
listening on ``tcp/127.0.0.1:7447`` (instance N: ``mavlink_defs.identity.ports(N).zenoh``) with multicast scouting off; a zenoh
config file (``config_file``) replaces that, e.g. to join a router.

zenoh is never allowed to stop the flying: a session that cannot be opened, or fails, is
dropped, counted, and retried every few seconds. The one exception is at start: a default
listener port held by another process (a stray companion) is :class:`PortInUse`, because
subscribers connecting there would watch that process instead of us.
"""
from __future__ import annotations

import json
import threading
import time

from modpilot.mavlink_defs.identity import ports
from modpilot.mavlink_defs.port_holder import require_free

RETRY_S = 3.0


def status_key(vehicle: str) -> str:
    return f"modpilot/{vehicle}/mission/status"


def events_key(vehicle: str) -> str:
    return f"modpilot/{vehicle}/mission/events"


def liveliness_key(vehicle: str) -> str:
    return f"modpilot/{vehicle}/companion"


LISTEN_HOST = "127.0.0.1"


def default_endpoint(instance: int) -> str:
    return f"tcp/{LISTEN_HOST}:{ports(instance).zenoh}"


def make_config(instance: int = 0, config_file: str | None = None, connect: str | None = None):
    import zenoh

    if config_file:
        return zenoh.Config.from_file(config_file)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    if connect:  # a subscriber: reach the companion's endpoint
        conf.insert_json5("connect/endpoints", json.dumps([connect]))
    else:
        conf.insert_json5("listen/endpoints", json.dumps([default_endpoint(instance)]))
    return conf


class StatusPublisher:
    def __init__(self, vehicle: str, instance: int = 0, config_file: str | None = None):
        self.vehicle, self.instance, self.config_file = vehicle, instance, config_file
        self.errors = 0
        self.last_error = ""
        self._session = self._status_pub = self._events_pub = self._token = self._queryable = None
        self._latest = json.dumps({"vehicle": vehicle, "phase": "waiting"})
        self._lock = threading.Lock()
        self._next_try = 0.0

    @property
    def connected(self) -> bool:
        return self._session is not None

    def check_listen_port(self) -> None:
        """Raise :class:`PortInUse` if the default listener's tcp port is held by another process.
        (With a config file, the file says where to listen and zenoh reports what fails.)"""
        if self.config_file:
            return
        require_free(LISTEN_HOST, ports(self.instance).zenoh, "tcp",
                     "the companion's zenoh status listens there (stop that process, or fly another --instance)")

    def ensure(self) -> None:
        """Open the session if it is not open and a retry is due; never raises."""
        if self._session is not None or time.monotonic() < self._next_try:
            return
        try:
            import zenoh

            session = zenoh.open(make_config(self.instance, self.config_file))
            self._status_pub = session.declare_publisher(status_key(self.vehicle))
            self._events_pub = session.declare_publisher(events_key(self.vehicle))
            self._token = session.liveliness().declare_token(liveliness_key(self.vehicle))
            self._queryable = session.declare_queryable(status_key(self.vehicle), self._answer)
            self._session = session
        except Exception as exc:  # no zenoh, a busy port, a bad config: fly on, try later
            self._fail(exc)

    def wait_for_subscribers(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for someone to subscribe to the events (a monitor, a test)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.ensure()
            try:
                if self._events_pub is not None and self._events_pub.matching_status.matching:
                    return True
            except Exception as exc:
                self._fail(exc)
            time.sleep(0.05)
        return False

    def _answer(self, query) -> None:
        with self._lock:
            latest = self._latest
        try:
            query.reply(status_key(self.vehicle), latest)
        except Exception as exc:
            self._fail(exc, keep=True)

    def _fail(self, exc: Exception, keep: bool = False) -> None:
        self.errors += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        self._next_try = time.monotonic() + RETRY_S
        if not keep:
            self.close()

    def publish_status(self, status: dict) -> None:
        text = json.dumps(status)
        with self._lock:
            self._latest = text
        self.ensure()
        if self._status_pub is not None:
            try:
                self._status_pub.put(text)
            except Exception as exc:
                self._fail(exc)

    def event(self, kind: str, **fields) -> None:
        self.ensure()
        if self._events_pub is not None:
            try:
                self._events_pub.put(json.dumps({"event": kind, "vehicle": self.vehicle, **fields}))
            except Exception as exc:
                self._fail(exc)

    def close(self) -> None:
        session, self._session = self._session, None
        for handle in (self._queryable, self._token, self._events_pub, self._status_pub):
            try:
                if handle is not None:
                    handle.undeclare()
            except Exception:
                pass
        self._status_pub = self._events_pub = self._token = self._queryable = None
        if session is not None:
            try:
                session.close()
            except Exception:
                pass
