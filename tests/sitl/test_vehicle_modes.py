"""The SITL's flight modes from another process over real MAVLink/UDP on loopback (pymavlink):
DO_SET_MODE and SET_MODE acknowledged, HEARTBEAT showing the mode, and the stabilised vehicle
flying exactly the in-process World's stabilised flight (one implementation of the loops)."""
import math
import time

import numpy as np
import pytest
from pymavlink import mavutil

from modpilot.mavlink_defs import modpilot as mav
from modpilot.mavlink_defs.flight_modes import MANUAL, STABILISED
from modpilot.mavlink_defs.manual_control import StickCommand, manual_control_to_stick
from modpilot.mavlink_defs.modes import CustomMode, set_mode_params
from modpilot.sitl import Controls, World
from tests.mavtools import MavPeer, SitlProcess

pytestmark = pytest.mark.slow


def _own(kind):
    return lambda m: m.get_type() == kind and m.get_srcSystem() == 1


TEXTS: list[str] = []  # the STATUSTEXTs heard while waiting for an ACK (the vehicle says the change first)


def _ack(peer: MavPeer, command: int, seconds: float = 5.0):
    got = peer.recv(seconds, until=lambda m: m.get_type() == "COMMAND_ACK" and m.command == command)
    TEXTS.extend(m.text for m in got if m.get_type() == "STATUSTEXT")
    acks = [m for m in got if m.get_type() == "COMMAND_ACK" and m.command == command]
    assert acks, f"no COMMAND_ACK for {command}"
    return acks[-1]


def _set_mode(peer: MavPeer, custom_mode: int, base_mode: int = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
    # MAV_CMD_DO_SET_MODE: param1 base_mode, param2 custom_mode (as MAVProxy's `mode FBWA` sends it)
    peer.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, base_mode, custom_mode,
                                               0, 0, 0, 0, 0))
    return _ack(peer, mav.MAV_CMD_DO_SET_MODE)


def _status_mode(sitl: SitlProcess, expected: str) -> str:
    """The status file's flight_mode once it shows ``expected`` (the file is rewritten once a second)."""
    deadline = time.monotonic() + 3.0
    while (mode := sitl.status()["flight_mode"]) != expected and time.monotonic() < deadline:
        time.sleep(0.1)
    return mode


def _heartbeat(peer: MavPeer):
    peer.recv(0.3)  # a HEARTBEAT sent before the change may still be on its way
    got = peer.recv(3.0, until=_own("HEARTBEAT"))
    return [m for m in got if _own("HEARTBEAT")(m)][-1]


def test_a_ground_station_sets_the_mode_and_the_heartbeat_names_it(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl, \
            MavPeer(sitl.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()
        assert sitl.status()["flight_mode"] == MANUAL  # the default
        # what MAVProxy's `mode FBWA` sends (pymavlink's set_mode_apm): ArduPlane's FBWA number is our stabilised
        fbwa = mavutil.mode_mapping_byname(mav.MAV_TYPE_FIXED_WING)["FBWA"]
        assert (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, fbwa) == set_mode_params(STABILISED)
        ack = _set_mode(gcs, fbwa)
        assert ack.result == mav.MAV_RESULT_ACCEPTED and (ack.target_system, ack.target_component) == (255, 190)
        assert "Mode stabilised" in TEXTS and _status_mode(sitl, STABILISED) == STABILISED
        # no companion: the failsafe flies (FAILSAFE shown), the selected mode waits for MANUAL_CONTROL
        hb = _heartbeat(gcs)
        assert hb.custom_mode == CustomMode.FAILSAFE and mavutil.mode_string_v10(hb) == "STABILIZE"
        # an unknown mode number, the failsafe's, one without the custom flag: DENIED, nothing changes
        for custom_mode, base_mode in [(7, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                       (CustomMode.FAILSAFE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                       (CustomMode.MANUAL, 0)]:
            assert _set_mode(gcs, custom_mode, base_mode).result == mav.MAV_RESULT_DENIED
        assert _status_mode(sitl, STABILISED) == STABILISED
        # the SET_MODE message (older ground stations): answered with COMMAND_ACK of its message id
        gcs.send(mav.MAVLink_set_mode_message(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, CustomMode.MANUAL))
        assert _ack(gcs, mav.MAVLINK_MSG_ID_SET_MODE).result == mav.MAV_RESULT_ACCEPTED
        assert _status_mode(sitl, MANUAL) == MANUAL


def _fly(peer: MavPeer, seconds_wall: float, **stick):
    """MANUAL_CONTROL every 25 ms of wall time; the own-ship's rolls (deg) and HEARTBEATs heard meanwhile."""
    rolls, beats = [], []
    for _ in range(round(seconds_wall / 0.025)):
        peer.manual_control(**stick)
        for m in peer.recv(0.025):
            if _own("ATTITUDE")(m):
                rolls.append(math.degrees(m.roll))
            elif _own("HEARTBEAT")(m):
                beats.append(m)
    return rolls, beats


def test_the_companions_sticks_are_bank_targets_and_the_mode_returns_after_the_failsafe(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2") as sitl, MavPeer(sitl.companion_port) as comp:
        comp.wait_for_vehicle()
        assert _set_mode(comp, CustomMode.STABILISED).result == mav.MAV_RESULT_ACCEPTED
        # y = 667 of 1000: 2/3 of the 45 deg roll limit, a 30 deg bank held (in manual: a rolling aircraft)
        rolls, beats = _fly(comp, 3.0, x=0, y=667, z=700, r=0)  # 6 s of sim time
        assert max(rolls) < 32.0 and all(abs(r - 30.0) < 2.0 for r in rolls[-40:]), rolls[-40:]
        assert beats[-1].system_status == mav.MAV_STATE_ACTIVE and beats[-1].custom_mode == CustomMode.STABILISED
        assert mavutil.mode_string_v10(beats[-1]) == "FBWA"
        silent = _heartbeat(comp)  # no MANUAL_CONTROL: the failsafe flies, and says so
        assert silent.custom_mode == CustomMode.FAILSAFE and silent.system_status == mav.MAV_STATE_CRITICAL
        _, beats = _fly(comp, 1.5, x=0, y=0, z=700, r=0)  # MANUAL_CONTROL back: the selected mode again
        assert beats[-1].custom_mode == CustomMode.STABILISED and _status_mode(sitl, STABILISED) == STABILISED


def test_a_vehicle_started_with_modes_manual_denies_the_stabilised_mode(tmp_path):
    with SitlProcess(tmp_path, "--scenario", "track", "--speed", "2", "--modes", "manual") as sitl, \
            MavPeer(sitl.gcs_port, 255, 190) as gcs:
        gcs.wait_for_vehicle()
        assert _set_mode(gcs, CustomMode.STABILISED).result == mav.MAV_RESULT_DENIED
        status = sitl.status()
    assert status["flight_mode"] == MANUAL and status["flight_modes"] == [MANUAL]


def _sticks(steps: int):
    """A stick sequence with every axis moving: (x, y, z, r) of MANUAL_CONTROL."""
    return [(int(300 * math.sin(k / 4)), int(600 * math.cos(k / 6)), 700, int(100 * math.sin(k / 3)))
            for k in range(steps)]


def test_the_stabilised_sitl_flies_the_in_process_worlds_flight(tmp_path):
    steps, sticks = 30, _sticks(30)
    wire = []
    with SitlProcess(tmp_path, "--scenario", "track", "--lockstep", "--seed", "5", "--noise", "10") as sitl, \
            MavPeer(sitl.companion_port) as comp:
        comp.wait_for_vehicle()
        assert _set_mode(comp, CustomMode.STABILISED).result == mav.MAV_RESULT_ACCEPTED
        for k, (x, y, z, r) in enumerate(sticks):
            comp.manual_control(x=x, y=y, z=z, r=r)
            got = comp.recv(5.0, until=lambda m: _own("ATTITUDE")(m) and m.time_boot_ms >= 200 * (k + 1))
            wire.append(next(m for m in reversed(got) if _own("ATTITUDE")(m)))
        hb = _heartbeat(comp)
    assert [m.time_boot_ms for m in wire] == [200 * (k + 1) for k in range(steps)]
    assert hb.custom_mode == CustomMode.STABILISED
    # in-process: the same scenario, seed and noise as `modpilot sitl`, the same sticks decoded the same way
    flights = {}
    for mode in (STABILISED, MANUAL):
        world = World("uav_type1", "track", control_period_s=0.2, seed=5, flight_mode=mode)
        world.reset(seed=5, noise_scale=10.0)
        stick, states = StickCommand(0.0, 0.0, 0.0, world.trim.throttle_norm), []
        for x, y, z, r in sticks:
            stick, _ = manual_control_to_stick(x, y, z, r, stick)
            states.append(world.step(Controls(**stick._asdict())).own)
        flights[mode] = np.array([[s.phi_rad, s.theta_rad, s.psi_rad, s.p_rps, s.q_rps, s.r_rps] for s in states])
    got = np.array([[m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed] for m in wire])
    got[:, 2] %= 2 * math.pi  # ATTITUDE.yaw is -pi..pi, the world's heading 0..2 pi
    assert np.abs(got - flights[STABILISED]).max() < 1e-5  # float32 on the wire: the same flight
    assert np.abs(got - flights[MANUAL]).max() > 0.05  # and not the manual one
