"""A failsafe flight as the SITL records and tells it: every STATUSTEXT once in the tlog, and one line in
its output each time the failsafe takes over or hands back -- also after the companion stopped, when the
vehicle flies on in the failsafe. The real SITL over UDP on loopback; pymavlink plays the companion."""
import signal

import pytest

from modpilot.mavlink_defs.modes import CustomMode
from modpilot.mavlink_defs.tlog import read_tlog
from tests.mavtools import MavPeer, SitlProcess

pytestmark = pytest.mark.slow

ENGAGED = "Failsafe: no MANUAL_CONTROL for 0.5 s, wings level"
CLEARED = "Failsafe cleared: MANUAL_CONTROL resumed"


def _own_heartbeat(custom_mode):
    return lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and m.custom_mode == custom_mode


def test_each_failsafe_statustext_is_recorded_once_and_the_sitl_says_the_vehicle_flies_on(tmp_path):
    tlog = tmp_path / "flight.tlog"
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2", "--tlog", str(tlog)) as sitl, \
            MavPeer(sitl.companion_port) as companion:
        companion.wait_for_vehicle()
        # no companion yet: the failsafe flies (engaged at 0.5 s of sim time)
        assert any(map(_own_heartbeat(CustomMode.FAILSAFE), companion.recv(5.0, _own_heartbeat(CustomMode.FAILSAFE))))
        flying = []
        for _ in range(40):  # the companion flies for 1 s of wall time (2 s of sim time), then stops
            companion.manual_control()
            flying += companion.recv(0.025)
        assert any(map(_own_heartbeat(CustomMode.MANUAL), flying + companion.recv(1.5, _own_heartbeat(
            CustomMode.MANUAL))))
        # silent: the failsafe flies on
        assert any(map(_own_heartbeat(CustomMode.FAILSAFE), companion.recv(5.0, _own_heartbeat(CustomMode.FAILSAFE))))
        sitl.proc.send_signal(signal.SIGTERM)
        out, err = sitl.proc.communicate(timeout=20)
    assert sitl.proc.returncode == 0, err
    texts = [m.text for _, m in read_tlog(tlog) if m.get_type() == "STATUSTEXT"]
    assert texts == [ENGAGED, CLEARED, ENGAGED], texts
    lines = out.splitlines()
    said = [line for line in lines if "failsafe" in line.lower() or "MANUAL_CONTROL resumed" in line]
    assert len(said) == 3, out
    assert said[0].startswith("sim time 0.5 s: no MANUAL_CONTROL yet: the failsafe flies the vehicle"), out
    assert "MANUAL_CONTROL resumed: the companion flies the vehicle again (manual)" in said[1], out
    assert "after" in said[2] and "accepted (the companion stopped or its link is lost): the vehicle flies on in " \
        "the failsafe" in said[2], out
