"""Flight records: one form for every flight, whatever recorded it.

A *flight* is a list of samples (dicts, SI units and degrees, names as below) with the
names of the modules that flew each phase and the events on the way. It is read from

* a **tlog** (the SITL's ``--tlog``, the monitor's ``--record``, MAVProxy's log): own-ship
  (``identity.OWN_SYSID``) and target (``TARGET_SYSID``) from GLOBAL_POSITION_INT, ATTITUDE
  (decoded by ``mavlink_defs.telemetry``) and VFR_HUD, the
  controls from the MANUAL_CONTROL the vehicle received, the active module from
  MODPILOT_MODULE_STATUS and the events from STATUSTEXT;
* a **flight JSON** (``{"label", "names", "events", "samples"}``) that evaluation
  (``modpilot eval --save-trajectories``), experiments (``trajectory.json``) and the demo
  write with :func:`save_flight`;
* a **companion record** (``modpilot companion --record``, JSON lines).

Sample fields: ``t_s``, ``phase`` (index of the active module), ``own_lat_deg``,
``own_lon_deg``, ``own_alt_m``, ``own_roll_deg``, ``own_pitch_deg``, ``own_heading_deg``,
``tas_mps``, ``tgt_lat_deg``, ``tgt_lon_deg``, ``tgt_alt_m``, ``tgt_heading_deg``, ``D_m``,
``AA_deg``, ``HCA_deg``, ``aileron``, ``elevator``, ``rudder``, ``throttle`` (normalised
controls). A source that lacks a field leaves it out; plots and exports skip what is missing.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from modpilot.companion.geometry import relative_geometry
from modpilot.mavlink_defs.identity import AUTOPILOT_COMPID, OWN_SYSID, TARGET_SYSID
from modpilot.mavlink_defs.manual_control import manual_control_to_stick
from modpilot.mavlink_defs.telemetry import decode_attitude, decode_global_position_int
from modpilot.mavlink_defs.tlog import read_tlog

FORMAT = "modpilot-flight-1"


class FlightFileError(ValueError):
    """A file that is not a flight record modpilot can read."""


@dataclass
class Flight:
    samples: list[dict]
    names: list[str] = field(default_factory=lambda: ["Module #1", "Module #2"])
    events: list[dict] = field(default_factory=list)  # {"t_s": ..., "text": ...}
    reached: list[dict] = field(default_factory=list)  # a plan's items reached: {"t_s": ..., "seq": ...}
    label: str = ""
    source: str = ""
    start_unix_s: float | None = None  # UTC wall-clock time of the first sample (a tlog's stamp); None: unknown


    def series(self, name: str) -> list[float]:
        return [s.get(name, math.nan) for s in self.samples]

    def has(self, name: str) -> bool:
        return any(name in s for s in self.samples)


class _Kin(NamedTuple):  # what companion.geometry needs of one aircraft
    lat_deg: float
    lon_deg: float
    alt_m: float
    psi_rad: float
    vn_mps: float
    ve_mps: float
    vd_mps: float


def add_geometry(sample: dict, own_v: tuple[float, float, float], tgt_v: tuple[float, float, float]) -> None:
    """D, AA, HCA of one sample from its positions, headings and the two velocities (NED, m/s)."""
    own = _Kin(sample["own_lat_deg"], sample["own_lon_deg"], sample["own_alt_m"],
               math.radians(sample.get("own_heading_deg", 0.0)), *own_v)
    tgt = _Kin(sample["tgt_lat_deg"], sample["tgt_lon_deg"], sample["tgt_alt_m"],
               math.radians(sample.get("tgt_heading_deg", 0.0)), *tgt_v)
    g = relative_geometry(own, tgt)
    sample.update(D_m=g.distance_m, AA_deg=math.degrees(g.aspect_angle_rad),
                  HCA_deg=math.degrees(g.heading_cross_angle_rad))


def save_flight(path: str | Path, samples: list[dict], names=("Module #1", "Module #2"), events=(),
                label: str = "", start_unix_s: float | None = None) -> Path:
    """Write a flight JSON; ``start_unix_s``: when the first sample was flown (None for a simulated
    flight with no wall clock)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"format": FORMAT, "label": label, "names": list(names), "events": list(events), "samples": samples}
    if start_unix_s is not None:
        data["start_unix_s"] = start_unix_s
    path.write_text(json.dumps(data))
    return path


FLIGHT_FILES = ("*.tlog", "*.json", "*.jsonl")  # what a folder of flights holds (the demo's, eval's)


def read_flight(path: str | Path) -> Flight:
    """Read a tlog, a flight JSON or a companion record (by content, not by name)."""
    path = Path(path)
    if path.is_dir():
        found = sorted(str(f) for pattern in FLIGHT_FILES for f in path.glob(pattern))
        hint = f"; in it: {', '.join(found[:3])}{' ...' if len(found) > 3 else ''}" if found else ""
        raise FlightFileError(f"{path} is a directory: expected a flight file (a .tlog, a flight .json or a "
                              f"companion .jsonl){hint}")
    if not path.is_file():
        raise FlightFileError(f"{path}: no such file (expected a .tlog, a flight .json or a companion .jsonl)")
    head = path.read_bytes()[:64]
    if head[8:9] in (b"\xfd", b"\xfe"):
        return _from_tlog(path)
    text = path.read_text(errors="replace")
    try:
        data = json.loads(text)
    except ValueError as exc:
        if text.lstrip().startswith("{"):  # one JSON object per line: a companion record
            return _from_companion_record(path, text)
        raise FlightFileError(f"{path}: not a tlog and not JSON ({exc}); expected a .tlog, a flight .json "
                              "(eval --save-trajectories, experiment trajectory.json) or a companion --record "
                              "file") from None
    if isinstance(data, dict) and "t_ms" in data and "own" in data:  # a companion record of one decision
        return _from_companion_record(path, text)
    if not isinstance(data, dict) or not isinstance(data.get("samples"), list):
        raise FlightFileError(f"{path}: JSON without a 'samples' list: not a flight record")
    start = data.get("start_unix_s")
    return Flight(samples=data["samples"], names=list(data.get("names") or ["Module #1", "Module #2"]),
                  events=list(data.get("events", [])), label=data.get("label", path.stem), source=str(path),
                  start_unix_s=float(start) if isinstance(start, (int, float)) else None)


def _from_companion_record(path: Path, text: str) -> Flight:
    samples, events = [], []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            r = json.loads(line)
            t = r["t_ms"] / 1000.0
            s = {"t_s": t, "phase": r["module"],
                 "own_lat_deg": r["own"][0], "own_lon_deg": r["own"][1], "own_alt_m": r["own"][2],
                 "tgt_lat_deg": r["target"][0], "tgt_lon_deg": r["target"][1], "tgt_alt_m": r["target"][2]}
        except (ValueError, KeyError, TypeError, IndexError) as exc:
            raise FlightFileError(f"{path}:{n}: not a companion record line ({exc!r})") from None
        if r.get("stick"):
            s.update(zip(("aileron", "elevator", "rudder", "throttle"), r["stick"]))
        samples.append(s)
        events += [{"t_s": t, "text": e} for e in r.get("events", [])]
    return Flight(samples=samples, events=events, label=path.stem, source=str(path))


def _from_tlog(path: Path) -> Flight:
    """One sample per own-ship GLOBAL_POSITION_INT, with the latest of everything else."""
    own: dict = {}
    tgt: dict = {}
    own_v = tgt_v = own_v_of_last = (0.0, 0.0, 0.0)
    latest: dict = {}  # airspeed and controls, carried into every sample until they change
    stick = None
    phase, names = 0, {}
    samples, events, reached = [], [], []
    start_unix_s = None  # the tlog's stamp of the first sample
    try:
        records = list(read_tlog(path))
    except ValueError as exc:
        raise FlightFileError(str(exc)) from None
    for stamp_s, msg in records:
        kind, src = msg.get_type(), msg.get_srcSystem()
        if kind == "GLOBAL_POSITION_INT":
            p = decode_global_position_int(msg)
            fields = {"lat_deg": p.lat_deg, "lon_deg": p.lon_deg, "alt_m": p.alt_m}
            v = (p.vn_mps, p.ve_mps, p.vd_mps)
            if src == TARGET_SYSID:
                tgt.update(fields)
                tgt_v = v
                if not math.isnan(p.heading_deg) and "heading_deg" not in tgt:
                    tgt["heading_deg"] = p.heading_deg
                if samples and "own_lat_deg" in samples[-1] and round(samples[-1]["t_s"] * 1000) == msg.time_boot_ms:
                    # the target's report of the same instant came after the own-ship's: use it
                    samples[-1].update({f"tgt_{k}": val for k, val in tgt.items()})
                    add_geometry(samples[-1], own_v_of_last, tgt_v)
            elif src == OWN_SYSID and msg.get_srcComponent() == AUTOPILOT_COMPID:
                own.update(fields)
                own_v = v
                if tgt:
                    s = {"t_s": msg.time_boot_ms / 1000.0, "phase": phase,
                         **{f"own_{k}": val for k, val in own.items()},
                         **{f"tgt_{k}": val for k, val in tgt.items()}, **latest}
                    add_geometry(s, own_v, tgt_v)
                    if not samples:
                        start_unix_s = stamp_s
                    samples.append(s)
                    own_v_of_last = own_v
        elif kind == "ATTITUDE":
            a = decode_attitude(msg)
            att = {"roll_deg": a.roll_deg, "pitch_deg": a.pitch_deg, "heading_deg": a.heading_deg}
            (tgt if src == TARGET_SYSID else own).update(att)
            if src == TARGET_SYSID and samples and round(samples[-1]["t_s"] * 1000) == msg.time_boot_ms:
                samples[-1].update({f"tgt_{k}": val for k, val in att.items()})
                add_geometry(samples[-1], own_v_of_last, tgt_v)
        elif kind == "VFR_HUD" and src == OWN_SYSID:
            latest["tas_mps"] = msg.airspeed
        elif kind == "MANUAL_CONTROL":
            stick, _ = manual_control_to_stick(msg.x, msg.y, msg.z, msg.r, stick)
            latest.update(aileron=stick.aileron_norm, elevator=stick.elevator_norm,
                            rudder=stick.rudder_norm, throttle=stick.throttle_norm)
        elif kind == "MODPILOT_MODULE_STATUS":
            phase = msg.active_module
            names[phase] = msg.module_name.rstrip("\x00") if isinstance(msg.module_name, str) else str(phase)
        elif kind == "MISSION_ITEM_REACHED" and src == OWN_SYSID:  # the vehicle judged a plan's item reached
            reached.append({"t_s": samples[-1]["t_s"] if samples else 0.0, "seq": msg.seq})
        elif kind == "STATUSTEXT":
            text = msg.text.rstrip("\x00") if isinstance(msg.text, str) else str(msg.text)
            event = {"t_s": samples[-1]["t_s"] if samples else 0.0, "text": f"sysid {src}: {text}"}
            if not events or events[-1] != event:  # the vehicle logs a text once per link it sends it on
                events.append(event)
    if not samples:
        raise FlightFileError(f"{path}: a tlog without own-ship (sysid {OWN_SYSID}) and target (sysid "
                              f"{TARGET_SYSID}) positions: nothing to draw")
    module_names = [names.get(i, f"Module #{i + 1}") for i in range(max(names, default=1) + 1)]
    return Flight(samples=samples, names=module_names, events=events, label=path.stem, source=str(path),
                  start_unix_s=start_unix_s, reached=reached)
