"""``modpilot tlog``: the messages of a tlog, decoded with our dialect (``mavlink_defs.modpilot``).

pymavlink's ``mavlogdump.py`` knows only pymavlink's own dialects: our messages (ids
45100-45199, e.g. MODPILOT_MODULE_STATUS) come out as ``UNKNOWN_45100``. This prints one
line per message as mavlogdump does (local time, then the message), or one JSON object per
line, from ``mavlink_defs.tlog.read_tlog`` with our dialect passed in.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TextIO

from modpilot.mavlink_defs.tlog import read_tlog


def _line(stamp_s: float, msg) -> str:
    """mavlogdump's default line: ``YYYY-mm-dd HH:MM:SS.cc: TYPE {field : value, ...}``."""
    return f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(stamp_s))}.{int(stamp_s * 100) % 100:02d}: {msg}"


def _record(stamp_s: float, msg) -> dict:
    fields = {k: (v.rstrip("\x00") if isinstance(v, str) else v) for k, v in msg.to_dict().items()
              if k != "mavpackettype"}
    return {"timestamp": stamp_s, "type": msg.get_type(), "sysid": msg.get_srcSystem(),
            "compid": msg.get_srcComponent(), **fields}


def dump_tlog(path: str | Path, out: TextIO, types: list[str] | None = None, as_json: bool = False) -> int:
    """Write the messages of tlog ``path`` (only ``types``, if given) to ``out``; returns how many."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: {'a directory' if path.is_dir() else 'no such file'} (expected a .tlog)")
    wanted = {t.upper() for t in types} if types else None
    count = 0
    for stamp_s, msg in read_tlog(path):
        if wanted is not None and msg.get_type() not in wanted:
            continue
        out.write((json.dumps(_record(stamp_s, msg)) if as_json else _line(stamp_s, msg)) + "\n")
        count += 1
    return count


__all__ = ["dump_tlog"]
