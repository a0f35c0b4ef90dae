"""Test helpers: start the real SITL as a subprocess; talk to it with pymavlink over UDP.

``SitlProcess`` runs ``python -m modpilot sitl ...`` and stops it by its handle;
``MavPeer`` is a raw UDP socket on one of the SITL's stream ports with a pymavlink codec,
playing the companion (sysid 1 compid 191) or a ground station (sysid 255).
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from modpilot.mavlink_defs import modpilot as mavlink2  # our dialect (common.xml + modpilot messages)
from modpilot.mavlink_defs.framing import pack
from modpilot.mavlink_defs.identity import ports

_BASE = int(os.environ.get("MODPILOT_TEST_INSTANCE_BASE", "20"))
_next_instance = [_BASE]


def fresh_instance() -> int:
    """A SITL instance number no other test in this run uses (mavlink_defs.identity.ports)."""
    _next_instance[0] += 1
    if _next_instance[0] > 99:  # ports + 20 x instance, 0..99 (mavlink_defs.identity): wrap to the base
        _next_instance[0] = _BASE
    return _next_instance[0]


class SitlProcess:
    def __init__(self, tmp_path: Path, *args: str, instance: int | None = None):
        self.instance = fresh_instance() if instance is None else instance
        self.status_path = tmp_path / f"status-{self.instance}.json"
        self.args = ["sitl", "--instance", str(self.instance), "--status-file", str(self.status_path), *args]
        self.proc = subprocess.Popen([sys.executable, "-m", "modpilot", *self.args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)

    @property
    def gcs_port(self) -> int:
        return ports(self.instance).gcs

    @property
    def companion_port(self) -> int:
        return ports(self.instance).companion

    def status(self) -> dict:
        deadline = time.time() + 5
        while time.time() < deadline:
            try:
                return json.loads(self.status_path.read_text())
            except (OSError, ValueError):
                time.sleep(0.05)
        raise AssertionError("the SITL wrote no status file")

    def final_status(self) -> dict:
        """Stop the SITL and read the status it writes as it closes: every count up to date (the file
        is otherwise rewritten once a wall-clock second, and a lockstep flight can be over sooner)."""
        assert self.stop() == 0, "the SITL did not stop cleanly"
        return json.loads(self.status_path.read_text())

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.communicate()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


class MavPeer:
    """A MAVLink endpoint bound to ``port`` on loopback (where the SITL sends a stream)."""

    def __init__(self, port: int, sysid: int = 1, compid: int = 191, key: bytes | None = None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.2)
        self.decoder = mavlink2.MAVLink(None)
        self.decoder.robust_parsing = True
        self.encoder = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if key is not None:
            self.encoder.signing.secret_key = key
            self.encoder.signing.sign_outgoing = True
            self.encoder.signing.timestamp = int((time.time() - 1_420_070_400) * 1e5)
        self.vehicle: tuple[str, int] | None = None
        self.last_sent = b""

    def recv(self, seconds: float, until=None) -> list:
        """Messages received for ``seconds`` of wall time (or until ``until(msg)`` is true)."""
        out = []
        deadline = time.time() + seconds
        while time.time() < deadline:
            try:
                data, addr = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            self.vehicle = addr
            for msg in self.decoder.parse_buffer(data) or []:
                out.append(msg)
                if until is not None and until(msg):
                    return out
        return out

    def wait_for_vehicle(self, seconds: float = 20.0) -> None:
        self.recv(seconds, until=lambda m: m.get_type() == "HEARTBEAT")
        assert self.vehicle is not None, "no HEARTBEAT from the SITL"

    def send(self, msg) -> bytes:
        assert self.vehicle is not None, "no vehicle address yet"
        data = pack(msg, self.encoder)
        self.send_raw(data)
        self.last_sent = data
        return data

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.vehicle)

    def manual_control(self, x=0, y=0, z=600, r=0, target=1):
        return self.send(mavlink2.MAVLink_manual_control_message(target, x, y, z, r, 0))

    def close(self) -> None:
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class UdpRelay:
    """A radio between the SITL's companion stream and a companion: relays both ways, and can cut the
    downlink (``cut()``: the vehicle's telemetry stops arriving altogether; ``restore()``).

    The SITL (instance ``vehicle``) sends to ``ports(vehicle).companion``, where the relay listens;
    it forwards to the companion of instance ``companion`` (``ports(companion).companion``) from a
    socket of its own, and forwards what the companion sends back to the SITL. Each MANUAL_CONTROL
    going up is time-stamped (``manual_control_wall``, time.monotonic).
    """

    def __init__(self, vehicle: int, companion: int):
        import threading

        self.near = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.near.bind(("127.0.0.1", ports(vehicle).companion))
        self.far = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.far.bind(("127.0.0.1", 0))
        self.companion_addr = ("127.0.0.1", ports(companion).companion)
        self.sitl_addr: tuple[str, int] | None = None
        self.down = False
        self.manual_control_wall: list[float] = []
        self._decoder = mavlink2.MAVLink(None)
        self._decoder.robust_parsing = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def cut(self) -> None:
        self.down = True

    def restore(self) -> None:
        self.down = False

    def _run(self) -> None:
        import select

        while not self._stop.is_set():
            ready, _, _ = select.select([self.near, self.far], [], [], 0.05)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self.near:
                    self.sitl_addr = addr
                    if not self.down:
                        self.far.sendto(data, self.companion_addr)
                elif self.sitl_addr is not None:
                    for msg in self._decoder.parse_buffer(data) or []:
                        if msg.get_type() == "MANUAL_CONTROL":
                            self.manual_control_wall.append(time.monotonic())
                    self.near.sendto(data, self.sitl_addr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.near.close()
        self.far.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
