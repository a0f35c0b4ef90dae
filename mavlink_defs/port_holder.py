"""Who holds a local UDP/TCP port: the message a program prints when it cannot bind.

Linux only (``/proc/net/{udp,tcp}`` give the socket inode of a bound port, ``/proc/<pid>/fd``
the process that owns it); elsewhere, or when the owner is not ours to see, the answer is
just the port. Every program that binds a port (``modpilot sitl``, ``companion``,
``monitor``) raises :class:`PortInUse` with :func:`describe_holder`'s words and exits 2.
"""
from __future__ import annotations

import errno
import os
import socket
from pathlib import Path


class PortInUse(OSError):
    """A port this program must bind is held by another process (exit 2)."""


def _inodes(port: int, proto: str) -> set[str]:
    found = set()
    for table in (f"/proc/net/{proto}", f"/proc/net/{proto}6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) > 9 and int(cols[1].rsplit(":", 1)[1], 16) == port:
                found.add(cols[9])
    return found


def holder(port: int, proto: str = "udp") -> tuple[int, str] | None:
    """(pid, command line) of the process bound to local ``port``, or None if unknown."""
    inodes = {f"socket:[{i}]" for i in _inodes(port, proto) if i != "0"}
    if not inodes:
        return None
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
            if any(os.readlink(f"/proc/{pid}/fd/{fd}") in inodes for fd in fds):
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                cmd = " ".join(cmd.split())
                return int(pid), cmd if len(cmd) <= 120 else cmd[:117] + "..."
        except OSError:
            continue
    return None


def describe_holder(host: str, port: int, proto: str = "udp") -> str:
    """'udp 127.0.0.1:14540 is in use by pid 123 (modpilot companion --instance 0)' or as much as is known."""
    who = holder(port, proto)
    where = f"{proto} {host}:{port} is in use"
    if who is None:
        return f"{where} by another process"
    pid, cmd = who
    return f"{where} by pid {pid} ({cmd or '?'})"


def require_free(host: str, port: int, proto: str, needed_for: str) -> None:
    """Raise :class:`PortInUse` (naming the holder) if local ``port`` cannot be bound now.

    A probe binds and closes at once; for TCP with SO_REUSEADDR, so that a socket left in
    TIME_WAIT by a process that has gone is not taken for a holder. ``needed_for`` ends the
    message (what the port is for, what to do)."""
    kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, kind) as probe:
        if kind == socket.SOCK_STREAM:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            if exc.errno != errno.EADDRINUSE:
                raise
            raise PortInUse(f"{describe_holder(host, port, proto)}: {needed_for}") from None
