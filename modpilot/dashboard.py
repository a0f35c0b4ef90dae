"""The monitor's terminal view (rich): one panel per vehicle, drawn from ``GroundStation.snapshot()``."""
from __future__ import annotations

import time

from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from modpilot.sitl.state import M_TO_FT

MPS_TO_KT = 1.943844
EVENTS_SHOWN = 8


def _f(value, fmt: str = "{:.1f}", missing: str = "-") -> str:
    return missing if value is None else fmt.format(value)


def _link(v: dict) -> Table:
    t = Table.grid(padding=(0, 1))
    t.add_column(style="bold")
    t.add_column()
    m = v.get("mavlink")
    if m is not None:
        style = {"ok": "green", "lost": "bold red", "waiting": "yellow"}[m["state"]]
        age = m["last_packet_age_s"]
        t.add_row("MAVLink", Text(f"{m['state']}" + (f" · last packet {age:.1f} s ago" if age is not None else
                                                       f" · listening on udp {m['listen']}"), style=style))
        own_hb = (v.get("own") or {}).get("heartbeat_age_s")
        tgt_hb = (v.get("target") or {}).get("heartbeat_age_s")
        t.add_row("heartbeat", f"vehicle {_f(own_hb, '{:.1f} s')} · target {_f(tgt_hb, '{:.1f} s')}")
        rates = m["rates_hz"]
        total = sum(rates.values())
        main = " ".join(f"{k.split('_')[0][:4]} {r:g}" for k, r in rates.items()
                        if k in ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "HEARTBEAT"))
        t.add_row("rates", f"{total:.0f} msg/s · {main}")
        t.add_row("packets", f"{m['received']} received · {m['dropped']} dropped · {m['bad']} bad")
        if m["failsafe"]:
            t.add_row("failsafe", Text("ENGAGED: the vehicle flies itself (no MANUAL_CONTROL)", style="bold red"))
    c = v.get("companion")
    if c is not None:
        alive = c["alive"]
        state = Text("up", style="green") if alive else Text("not seen" if alive is None else "gone",
                                                               style="yellow" if alive is None else "bold red")
        age = c["status_age_s"]
        state.append(f" · status {age:.1f} s ago" if age is not None else " · no status yet", style="default")
        t.add_row("companion", state)
    return t


def _flight(v: dict) -> Table:
    t = Table(box=None, padding=(0, 1), show_edge=False)
    for col in ("", "lat", "lon", "alt", "speed", "roll", "pitch", "hdg"):
        t.add_column(col, justify="right" if col else "left", style="bold" if not col else None)
    for label, a in (("UAV", v.get("own")), ("target", v.get("target"))):
        if a is None:
            t.add_row(label, "-", "-", "-", "-", "-", "-", "-")
            continue
        speed = a["airspeed_mps"] if a["airspeed_mps"] is not None else a["groundspeed_mps"]
        t.add_row(label, _f(a["lat_deg"], "{:.5f}"), _f(a["lon_deg"], "{:.5f}"),
                  _f(a["alt_m"] * M_TO_FT if a["alt_m"] is not None else None, "{:,.0f} ft"),
                  _f(speed * MPS_TO_KT if speed is not None else None, "{:.0f} kt"),
                  _f(a["roll_deg"], "{:+.0f}°"), _f(a["pitch_deg"], "{:+.0f}°"), _f(a["heading_deg"], "{:03.0f}°"))
    return t


def _mission(v: dict) -> Table:
    t = Table.grid(padding=(0, 1))
    t.add_column(style="bold")
    t.add_column()
    g = v.get("geometry")
    if g:
        t.add_row("geometry", f"D {g['D_m'] / 1000:.2f} km · AA {g['AA_deg']:.0f}° · HCA {g['HCA_deg']:.0f}°")
    status = (v.get("companion") or {}).get("status")
    module = (v.get("mavlink") or {}).get("module")
    if status:
        phase = status.get("phase", "?")
        style = {"succeeded": "bold green", "failed": "bold red", "link_lost": "bold red"}.get(phase, "cyan")
        line = Text(phase, style=style)
        line.append(f" · module {status.get('active_module')} ({status.get('mission')}) · "
                    f"{status.get('steps')} steps · {status.get('handovers')} handover(s)", style="default")
        if status.get("termination"):
            line.append(f" · ended by {status['termination']}")
        t.add_row("mission", line)
    elif module:
        t.add_row("mission", f"{module['phase']} · module {module['active_module']} · {module['steps']} steps · "
                  f"{module['handovers']} handover(s) (from MAVLink)")
    else:
        t.add_row("mission", Text("no companion report yet", style="yellow"))
    plan = (v.get("mavlink") or {}).get("plan")
    if status and status.get("item") is not None:  # the companion flies a plan: the item and its module
        t.add_row("plan", f"item {status['item']} of {status.get('items')} ({status.get('item_kind')}) · "
                  f"{status.get('active_module')} flies it")
    elif plan:
        shown = "done" if plan["state"] == "complete" else f"item {plan['seq']}"
        t.add_row("plan", f"{shown} of {plan['total']} · {plan['state']}{' in AUTO' if plan['auto'] else ''} "
                  "(from MAVLink)")
    return t


def _events(v: dict) -> Table:
    t = Table.grid(padding=(0, 1))
    t.add_column(style="dim")
    t.add_column(style="dim")
    t.add_column()
    for e in v["events"][-EVENTS_SHOWN:]:
        t.add_row(time.strftime("%H:%M:%S", time.localtime(e["wall"])), e["source"], e["text"])
    if not v["events"]:
        t.add_row("", "", Text("no events yet", style="dim"))
    return t


def render(snapshot: dict):
    panels = []
    for v in snapshot["vehicles"]:
        title = v["vehicle"] + (f" · instance {v['instance']}" if v["instance"] is not None else " · zenoh only")
        panels.append(Panel(Group(_link(v), Text(""), _flight(v), Text(""), _mission(v), Text(""),
                                  Text("events", style="bold underline"), _events(v)), title=title,
                            title_align="left"))
    footer = Text(f"modpilot monitor · up {snapshot['uptime_s']:.0f} s · zenoh "
                  f"{'on' if snapshot['zenoh'] else 'off'}" +
                  (f" · recording to {snapshot['recording']}" if snapshot["recording"] else "") +
                  " · Ctrl-C to quit", style="dim")
    return Group(*panels, footer)
