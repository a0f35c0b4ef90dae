"""What `modpilot companion` tells a person, line by line as it happens (a piped log): the address it
waits on before any vehicle is there, the vehicle and its modules, each handover, the mission's end.
Real processes: the companion first, then the SITL in lockstep, over UDP on loopback."""
import json
import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from modpilot.companion.missions import load_mission
from modpilot.mavlink_defs.identity import ports
from tests.mavtools import SitlProcess, fresh_instance

pytestmark = pytest.mark.slow

BASELINE = Path(__file__).resolve().parents[2] / "modules" / "baseline"  # the guidance law's modules

TIMEOUT_STEPS = 20  # the tracking mission of the test ends by timeout after this many steps


def _graph(tmp_path, ending: str):
    """pursuit-approach on an approach that succeeds at once (a handover after step 1), then pursuit-track on
    a tracking mission that ends by timeout after TIMEOUT_STEPS (``ending`` "timeout") or at once ("success")."""
    easy = tmp_path / "approach-easy.toml"
    easy.write_text(open(load_mission("approach").source).read().replace("distance_km = 8.0", "distance_km = 100.0"))
    track = open(load_mission("track").source).read()
    track = (track.replace("timeout_steps = 3000", f"timeout_steps = {TIMEOUT_STEPS}") if ending == "timeout" else
             track.replace("distance_km = 2.4", "distance_km = 100.0").replace("aspect_angle_max_deg = 50.0",
             "aspect_angle_max_deg = 180.0").replace("heading_error_max_deg = 5.0", "heading_error_max_deg = 180.0"))
    (tmp_path / "track-short.toml").write_text(track)
    graph = tmp_path / "graph.toml"
    graph.write_text(f'[[modules]]\nname = "module1"\npath = "{BASELINE / "pursuit-approach"}"\nmission = "{easy}"\n\n'
                     f'[[modules]]\nname = "module2"\npath = "{BASELINE / "pursuit-track"}"\n'
                     f'mission = "{tmp_path / "track-short.toml"}"\n')
    return graph


def _lines_of(proc) -> queue.Queue:
    lines: queue.Queue = queue.Queue()

    def read():
        for line in proc.stdout:
            lines.put((time.monotonic(), line.rstrip("\n")))
        lines.put((time.monotonic(), None))

    threading.Thread(target=read, daemon=True).start()
    return lines


def _next(lines: queue.Queue, pattern: str, seconds: float, proc=None) -> tuple[float, str]:
    deadline = time.monotonic() + seconds
    while (left := deadline - time.monotonic()) > 0:
        try:
            at, line = lines.get(timeout=left)
        except queue.Empty:
            break
        assert line is not None, (f"the companion's output ended before a line matching {pattern!r}"
                                  f"{': ' + proc.stderr.read() if proc is not None else ''}")
        if re.search(pattern, line):
            return at, line
    raise AssertionError(f"no line matching {pattern!r} within {seconds:g} s")


@pytest.mark.parametrize("ending", ["timeout", "success"])
def test_the_companion_says_where_it_waits_each_handover_and_the_mission_end_as_they_happen(tmp_path, ending):
    inst = fresh_instance()
    summary = tmp_path / "companion.json"
    proc = subprocess.Popen([sys.executable, "-m", "modpilot", "companion", "--instance", str(inst), "--graph",
                             str(_graph(tmp_path, ending)), "--lockstep", "--no-zenoh", "--connect-timeout", "90",
                             "--summary-json", str(summary)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    lines = _lines_of(proc)
    try:
        started = time.monotonic()
        at, waiting = _next(lines, "waiting for the vehicle", 60, proc)
        # said at once, while it waits: no vehicle exists yet
        assert waiting == f"waiting for the vehicle on udp 127.0.0.1:{ports(inst).companion}…"
        assert proc.poll() is None and at - started < 60
        with SitlProcess(tmp_path, "--scenario", "approach+track", "--lockstep", instance=inst):
            _, vehicle = _next(lines, "^vehicle at udp", 60)
            _, handover = _next(lines, "^handover", 60)
            _, end = _next(lines, "^mission ", 60)
            proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
        err = proc.stderr.read()
        proc.wait()
    assert re.fullmatch(r"vehicle at udp 127\.0\.0\.1:\d+ \(uav_type1\), t=0\.0 s: flying module1 \(approach\) -> "
                        r"module2 \(track\) in the manual mode", vehicle), vehicle
    assert re.fullmatch(r"handover module1 -> module2 at t=0\.2 s \(after 1 steps\)", handover), handover
    if ending == "timeout":
        t_s = 0.2 * (1 + TIMEOUT_STEPS)
        assert end == (f"mission failed (timeout) at t={t_s:.1f} s: module2 (track) after {TIMEOUT_STEPS} steps, "
                       f"{1 + TIMEOUT_STEPS} decisions in all"), end
        assert proc.returncode == 1, err
    else:
        assert end == "mission succeeded (success) at t=0.4 s: module2 (track) after 1 steps, 2 decisions in all"
        assert proc.returncode == 0, err
    assert json.loads(summary.read_text())["aircraft"] == "uav_type1"  # the vehicle's (MP_AIRCRAFT), modules given
