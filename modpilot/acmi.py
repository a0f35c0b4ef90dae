"""``modpilot export-acmi``: a flight as a Tacview ACMI 2.2 text file.

The format (tacview.net/documentation/acmi): the two header lines, global properties on
object ``0`` (``ReferenceTime``: when the flight began, the UTC time of its first sample --
a tlog's stamp -- left out for a simulated flight that has no wall clock; ``RecordingTime``:
when the file was written; ``Title``), then frames -- ``#<seconds>`` followed by one line
per object, ``<hex id>,T=<lon>|<lat>|<alt m>|<roll>|<pitch>|<yaw>`` (degrees; yaw = true
heading) plus properties the first time. Events are ``0,Event=Message|<id>|<text>``.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

from .records import Flight

OWN_ID, TARGET_ID = "101", "102"  # hexadecimal object ids


def _text(value: str) -> str:
    """A property value: commas and line ends escaped with a backslash (ACMI 2.2)."""
    return value.replace("\\", "\\\\").replace(",", "\\,").replace("\n", "\\\n")


def _transform(s: dict, prefix: str) -> str | None:
    try:
        lon, lat, alt = s[f"{prefix}_lon_deg"], s[f"{prefix}_lat_deg"], s[f"{prefix}_alt_m"]
    except KeyError:
        return None
    if not all(math.isfinite(v) for v in (lon, lat, alt)):
        return None
    angles = [s.get(f"{prefix}_{k}_deg") for k in ("roll", "pitch", "heading")]
    if all(a is not None and math.isfinite(a) for a in angles):
        return f"T={lon:.7f}|{lat:.7f}|{alt:.1f}|{angles[0]:.1f}|{angles[1]:.1f}|{angles[2]:.1f}"
    return f"T={lon:.7f}|{lat:.7f}|{alt:.1f}"


def _utc(unix_s: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(unix_s))


def write_acmi(flight: Flight, out: str | Path, reference_unix_s: float | None = None,
               own_name: str = "modpilot UAV", target_name: str = "target") -> Path:
    """Write ``flight`` to ``out``; frame times are seconds since ``ReferenceTime``: the flight's start
    (``reference_unix_s``, default ``flight.start_unix_s``; unknown: frames count from the first sample)."""
    if not flight.samples:
        raise ValueError(f"{flight.source or 'flight'}: no samples to export")
    start = reference_unix_s if reference_unix_s is not None else flight.start_unix_s
    header = [f"0,ReferenceTime={_utc(math.floor(start))}"] if start is not None else []
    # ReferenceTime is whole seconds: its fraction moves into the frame times
    t0 = flight.samples[0]["t_s"] - (start - math.floor(start) if start is not None else 0.0)
    lines = ["FileType=text/acmi/tacview", "FileVersion=2.2", *header, f"0,RecordingTime={_utc(time.time())}",
             f"0,Title={_text(flight.label or 'modpilot flight')}", "0,DataSource=modpilot", "0,DataRecorder=modpilot"]
    props = {OWN_ID: f",Name={own_name},Type=Air+FixedWing,Coalition=Allies,Color=Blue,Pilot=modpilot",
             TARGET_ID: f",Name={target_name},Type=Air+FixedWing,Coalition=Enemies,Color=Red"}
    events = sorted(flight.events, key=lambda e: e["t_s"])
    e = 0
    last_phase = None
    names = flight.names
    for s in flight.samples:
        t = s["t_s"] - t0
        lines.append(f"#{t:.2f}")
        for obj, prefix in ((OWN_ID, "own"), (TARGET_ID, "tgt")):
            tr = _transform(s, prefix)
            if tr is not None:
                lines.append(f"{obj},{tr}{props.pop(obj, '')}")
        phase = s.get("phase")
        if phase is not None and phase != last_phase:
            name = names[phase] if phase < len(names) else f"phase {phase}"
            lines.append(f"0,Event=Message|{OWN_ID}|{_text(name)} flying")
            last_phase = phase
        while e < len(events) and events[e]["t_s"] <= s["t_s"]:
            lines.append(f"0,Event=Message|{OWN_ID}|{_text(events[e]['text'])}")
            e += 1
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out
