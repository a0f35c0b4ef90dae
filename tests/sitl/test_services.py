"""The SITL's pieces on their own, in-process: failsafe, stream schedule, services, the lock port."""
import math
from collections import Counter

import pytest

from modpilot.mavlink_defs import modpilot as mav
from modpilot.mavlink_defs.identity import AIRCRAFT_PARAM, INSTANCES, RUN_ID_PARAM, aircraft_code, ports, sitl_lock_port
from modpilot.sitl.control import ControlInput
from modpilot.sitl.failsafe import failsafe_controls, failsafe_due
from modpilot.sitl.fdm import TrimResult
from modpilot.sitl.loop import Pacer
from modpilot.mavlink_defs.modes import CustomMode
from modpilot.sitl.services import (CommandService, MissionService, ModeService, ParameterService, timesync_reply,
                                    vehicle_modes, vehicle_parameters)
from modpilot.sitl.stabilised import StabilisedModeUnavailable
from modpilot.sitl.telemetry import TelemetryBuilder
from modpilot.sitl.services.protocol_version import CRC_EXTRA, MSG_ID, decode_payload, protocol_version
from modpilot.sitl.state import AircraftState
from modpilot.sitl.streams import DEFAULT_RATES_HZ, StreamSchedule, stream_ids

GCS = (255, 190)
TRIM = TrimResult(throttle_norm=0.62, pitch_trim_norm=0.0, alpha_rad=0.03, theta_rad=0.03)


def own(**kw) -> AircraftState:
    base = dict(time_s=0.0, lat_deg=45.0, lon_deg=7.0, alt_m=7600.0, vn_mps=150.0, ve_mps=0.0, vd_mps=0.0,
                u_mps=150.0, v_mps=0.0, w_mps=0.0, phi_rad=0.0, theta_rad=TRIM.theta_rad, psi_rad=0.0,
                p_rps=0.0, q_rps=0.0, r_rps=0.0, tas_mps=150.0)
    return AircraftState(**{**base, **kw})


def wire(msg, src=GCS):
    """``msg`` as the vehicle receives it: packed by ``src``, decoded (so it has a real header)."""
    data = bytes(msg.pack(mav.MAVLink(None, srcSystem=src[0], srcComponent=src[1])))
    return mav.MAVLink(None).parse_buffer(data)[0]


# ---------------------------------------------------------------- failsafe
def test_failsafe_engages_only_after_the_timeout():
    assert not failsafe_due(0.5, 0.0, 0.5)  # exactly the timeout: not yet
    assert failsafe_due(0.525, 0.0, 0.5)  # one tick (1/40 s) later
    assert not failsafe_due(10.0, 9.6, 0.5)


def test_failsafe_holds_wings_level_at_trim_with_the_right_signs():
    level = failsafe_controls(own(), TRIM)
    assert (level.aileron_norm, level.elevator_norm, level.rudder_norm) == (0.0, 0.0, 0.0)
    assert level.throttle_norm == TRIM.throttle_norm
    right_wing_down = failsafe_controls(own(phi_rad=0.2), TRIM)
    assert right_wing_down.aileron_norm == pytest.approx(-0.3)  # stick left
    nose_high = failsafe_controls(own(theta_rad=TRIM.theta_rad + 0.1), TRIM)
    assert nose_high.elevator_norm == pytest.approx(0.2)  # stick forward: nose down
    assert failsafe_controls(own(r_rps=0.4), TRIM).rudder_norm == pytest.approx(-0.2)
    inverted = failsafe_controls(own(phi_rad=math.pi, theta_rad=-1.2), TRIM)
    assert inverted.aileron_norm == -1.0 and inverted.elevator_norm == -1.0  # clipped to the stick's range


# ---------------------------------------------------------------- stream schedule
def sends(schedule, name, stream, ticks):
    return sum(schedule.due(name, stream, now) for now in range(ticks))


def test_every_stream_at_its_default_rate_over_ten_seconds():
    s = StreamSchedule(1 / 40, ["gcs"], mav)
    for stream, hz in DEFAULT_RATES_HZ.items():
        assert sends(s, "gcs", stream, 400) == round(10 * hz), stream


def test_set_interval_off_default_and_microseconds_on_one_link_only():
    s = StreamSchedule(1 / 40, ["gcs", "companion"], mav)
    assert s.set_interval_us("gcs", "ATTITUDE", 500_000, now=0)
    assert sends(s, "gcs", "ATTITUDE", 400) == 20 and sends(s, "companion", "ATTITUDE", 400) == 200
    assert s.interval_us("gcs", "ATTITUDE") == 500_000
    assert s.set_interval_us("gcs", "ATTITUDE", -1, now=400) and s.interval_us("gcs", "ATTITUDE") == -1
    assert sends(s, "gcs", "ATTITUDE", 400) == 0
    assert s.set_interval_us("gcs", "ATTITUDE", 0, now=0) and s.interval_us("gcs", "ATTITUDE") == 50_000
    assert not s.set_interval_us("gcs", "ATTITUDE", -2, now=0)
    assert s.set_interval_us("gcs", "ATTITUDE", 1000, now=0) and s.interval_us("gcs", "ATTITUDE") == 25_000  # a tick


def test_request_data_stream_groups_and_lockstep_ticks():
    s = StreamSchedule(0.2, ["companion"], mav)  # lockstep: one tick per control period
    assert sends(s, "companion", "ATTITUDE", 50) == 50  # 20 Hz -> one per period
    assert s.request_data_stream("companion", mav.MAV_DATA_STREAM_EXTRA1, 1.0, True, now=0) == 1
    assert sends(s, "companion", "ATTITUDE", 50) == 10
    assert s.request_data_stream("companion", mav.MAV_DATA_STREAM_ALL, 0, False, now=0) == 10  # incl. MISSION_CURRENT
    assert sends(s, "companion", "GLOBAL_POSITION_INT", 50) == 0 and sends(s, "companion", "HEARTBEAT", 50) == 10
    assert s.request_data_stream("companion", mav.MAV_DATA_STREAM_RC_CHANNELS, 1.0, True, now=0) == 0  # none of ours


def test_stream_ids_tell_the_target_from_the_own_ship():
    ids = stream_ids(mav)
    assert ids[(mav.MAVLINK_MSG_ID_ATTITUDE, False)] == "ATTITUDE"
    assert ids[(mav.MAVLINK_MSG_ID_ATTITUDE, True)] == "TARGET_ATTITUDE"
    assert (mav.MAVLINK_MSG_ID_ADSB_VEHICLE, True) not in ids


# ---------------------------------------------------------------- parameters
def params(run_id=4242, aircraft="uav_type2"):
    return ParameterService(mav, vehicle_parameters(failsafe_timeout_s=0.5, control_sysid=1, control_compid=191,
                                                    speed=1.0, seed=3, aircraft=aircraft, run_id=run_id))


def test_parameter_list_in_index_order_with_identity():
    p = params()
    values = p.on_request_list()
    assert [v.param_index for v in values] == list(range(len(values)))
    assert all(v.param_count == len(values) and v.param_type == mav.MAV_PARAM_TYPE_REAL32 for v in values)
    by_name = {v.param_id: v.param_value for v in values}
    assert by_name[AIRCRAFT_PARAM] == aircraft_code("uav_type2") == 2.0 and by_name[RUN_ID_PARAM] == 4242.0
    assert params(run_id=None).values[RUN_ID_PARAM] == 0.0 and params(aircraft="f16").values[AIRCRAFT_PARAM] == 0.0


def test_parameter_read_by_index_then_by_name_and_unknown():
    p = params()
    assert p.on_request_read(b"", 0)[0].param_id == p.names[0]
    assert p.on_request_read(b"MP_RUN_ID\0\0", -1)[0].param_value == 4242.0
    assert p.on_request_read(b"NOPE", -1) == [] and p.on_request_read(b"", 99) == []


@pytest.mark.parametrize("name, value, accepted, now", [
    ("FS_TIMEOUT", 2.0, True, 2.0), ("FS_TIMEOUT", 0.0, False, 0.5), ("FS_TIMEOUT", math.nan, False, 0.5),
    ("MC_COMPID", 190.0, True, 190.0), ("MC_COMPID", 256.0, False, 191.0), ("MC_SYSID", 1.5, False, 1.0),
    (RUN_ID_PARAM, 7.0, False, 4242.0), (AIRCRAFT_PARAM, 1.0, False, 2.0), ("SIM_SPEED", 4.0, False, 1.0),
])
def test_parameter_set_answers_with_the_value_in_force(name, value, accepted, now):
    p = params()
    replies, ok = p.on_set(name.encode(), value)
    assert ok is accepted and replies[0].param_value == now and p.values[name] == now


def test_parameter_set_of_an_unknown_name_gets_nothing():
    assert params().on_set(b"NOPE", 1.0) == ([], None)


# ---------------------------------------------------------------- missions
HOME = (47.0, 8.0, 600.0)  # (lat, lon, alt AMSL) of a store's HOME_POSITION


@pytest.mark.parametrize("mission_type", [mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE,
                                          mav.MAV_MISSION_TYPE_RALLY])
def test_an_empty_store_of_each_mission_type(mission_type):
    m = MissionService(mav, HOME, stores=False)  # the target's: it takes no plan from anyone
    (count,) = m.handle(wire(mav.MAVLink_mission_request_list_message(1, 1, mission_type)))
    assert (count.get_type(), count.count, count.mission_type) == ("MISSION_COUNT", 0, mission_type)
    assert (count.target_system, count.target_component) == GCS
    (ack,) = m.handle(wire(mav.MAVLink_mission_count_message(1, 1, 5, mission_type)))
    assert (ack.type, ack.mission_type, ack.target_system) == (mav.MAV_MISSION_DENIED, mission_type, GCS[0])
    (ack,) = m.handle(wire(mav.MAVLink_mission_count_message(1, 1, 0, mission_type)))
    assert ack.type == mav.MAV_MISSION_ACCEPTED
    (ack,) = m.handle(wire(mav.MAVLink_mission_request_int_message(1, 1, 0, mission_type)))
    assert ack.type == mav.MAV_MISSION_INVALID_SEQUENCE


def test_mission_clear_set_current_items_and_acks():
    m = MissionService(mav, HOME, stores=False)
    (ack,) = m.handle(wire(mav.MAVLink_mission_clear_all_message(1, 1, mav.MAV_MISSION_TYPE_ALL)))
    assert (ack.type, ack.mission_type) == (mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_ALL)
    current, text = m.handle(wire(mav.MAVLink_mission_set_current_message(1, 1, 3)))
    assert (current.seq, current.total, current.mission_state) == (0, 65535, mav.MISSION_STATE_NO_MISSION)
    assert b"Mission item 3 does not exist" in (text.text if isinstance(text.text, bytes) else text.text.encode())
    item = mav.MAVLink_mission_item_int_message(1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                mav.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 450000000, 70000000, 100)
    assert m.handle(wire(item))[0].type == mav.MAV_MISSION_DENIED
    assert m.handle(wire(mav.MAVLink_mission_ack_message(1, 1, mav.MAV_MISSION_ACCEPTED))) == []
    assert m.handle(wire(mav.MAVLink_param_request_list_message(1, 1))) is None  # not a mission message


# ---------------------------------------------------------------- commands
def commands(once=None):
    schedule = StreamSchedule(1 / 40, ["gcs"], mav)
    streams = {i: s for (i, tgt), s in stream_ids(mav).items() if not tgt}
    built = []

    def build(stream, link):
        built.append(stream)
        return mav.MAVLink_statustext_message(mav.MAV_SEVERITY_INFO, stream.encode())
    return CommandService(mav, schedule, streams, build, once), schedule, built


def command(cmd, p1=0.0, p2=0.0):
    return wire(mav.MAVLink_command_long_message(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0))


def test_request_message_sends_it_then_acks():
    version = mav.MAVLink_autopilot_version_message(0, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1)
    svc, _, built = commands({mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda: version})
    got, ack = svc.handle("gcs", command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION), 0)
    assert got is version and ack.result == mav.MAV_RESULT_ACCEPTED
    assert (ack.command, ack.target_system, ack.target_component) == (mav.MAV_CMD_REQUEST_MESSAGE, *GCS)
    got, ack = svc.handle("gcs", command(mav.MAV_CMD_GET_HOME_POSITION), 0)
    assert built == ["HOME_POSITION"] and ack.result == mav.MAV_RESULT_ACCEPTED
    (ack,) = svc.handle("gcs", command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_CAMERA_INFORMATION), 0)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    (ack,) = svc.handle("gcs", command(mav.MAV_CMD_REQUEST_PROTOCOL_VERSION), 0)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED  # only where a PROTOCOL_VERSION builder is given


def test_message_intervals_set_and_get():
    svc, schedule, _ = commands()
    (ack,) = svc.handle("gcs", command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 100_000), 0)
    assert ack.result == mav.MAV_RESULT_ACCEPTED and schedule.interval_us("gcs", "ATTITUDE") == 100_000
    interval, ack = svc.handle("gcs", command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE), 0)
    assert (interval.message_id, interval.interval_us, ack.result) == (mav.MAVLINK_MSG_ID_ATTITUDE, 100_000,
                                                                       mav.MAV_RESULT_ACCEPTED)
    interval, _ = svc.handle("gcs", command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE), 0)
    assert interval.interval_us == 0  # MESSAGE_INTERVAL: 0 = not available
    (ack,) = svc.handle("gcs", command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1e5), 0)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    (ack,) = svc.handle("gcs", command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, -5), 0)
    assert ack.result == mav.MAV_RESULT_DENIED
    (ack,) = svc.handle("gcs", command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1), 0)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED


# ---------------------------------------------------------------- protocol version, timesync
def test_protocol_version_is_a_mavlink2_frame_of_message_300():
    data = bytes(protocol_version(mav).pack(mav.MAVLink(None, srcSystem=1, srcComponent=1)))
    assert data[0] == mav.PROTOCOL_MARKER_V2
    payload_len = data[1]
    assert int.from_bytes(data[7:10], "little") == MSG_ID
    crc = mav.x25crc(data[1:10 + payload_len])
    crc.accumulate(bytes([CRC_EXTRA]))
    assert int.from_bytes(data[10 + payload_len:12 + payload_len], "little") == crc.crc
    fields = decode_payload(data[10:10 + payload_len])
    assert (fields["version"], fields["min_version"], fields["max_version"]) == (200, 100, 200)


def test_timesync_answers_requests_only():
    (reply,) = timesync_reply(mav, mav.MAVLink_timesync_message(0, 123), sim_s=1.5)
    assert (reply.tc1, reply.ts1) == (1_500_000_000, 123)
    assert timesync_reply(mav, mav.MAVLink_timesync_message(5, 123), sim_s=1.5) == []


# ---------------------------------------------------------------- ports, pacing
def test_the_sitl_lock_port_collides_with_no_port_of_any_instance():
    every = [p for n in INSTANCES for p in (*ports(n), sitl_lock_port(n))]
    assert len(every) == len(set(every)) == 4 * len(INSTANCES)
    assert (sitl_lock_port(0), sitl_lock_port(99)) == (18570, 20550)


def test_pacer_reports_no_lag_before_a_tick():
    assert Pacer(1 / 40, 1.0).lag_ms() == {"p50": None, "p99": None, "max": None}


# ---------------------------------------------------------------- who flies
def manual(x=0, y=500, z=600, r=0, target=1, src=(1, 191)):
    return wire(mav.MAVLink_manual_control_message(target, x, y, z, r, 0), src)


def test_only_the_sender_flies_and_silence_engages_the_failsafe():
    c, counters = ControlInput(TRIM, (1, 191), failsafe_timeout_s=0.5, lockstep=False), Counter()
    assert not c.on_manual_control(manual(src=(1, 42)), 0.1, counters)
    assert not c.on_manual_control(manual(target=3), 0.1, counters)
    assert counters == {"unauthorized_control": 1, "other_sysid": 1} and c.accepted == 0
    c.on_manual_control(manual(y=500), 0.2, counters)
    assert c.controls(own()).aileron_norm == pytest.approx(0.5) and c.throttle_norm == pytest.approx(0.6)
    assert not c.engage_if_silent(0.7) and c.engage_if_silent(0.725) and not c.engage_if_silent(0.75)
    assert c.failsafe and c.throttle_norm == TRIM.throttle_norm and c.controls(own()).aileron_norm == 0.0
    assert c.on_manual_control(manual(), 0.8, counters) and not c.failsafe  # released
    assert c.pending_ticks == 0  # real time: nothing to fly ahead


def test_lockstep_counts_control_periods_and_never_engages_the_failsafe():
    c = ControlInput(TRIM, (1, 191), failsafe_timeout_s=0.5, lockstep=True)
    for _ in range(3):
        c.on_manual_control(manual(), 0.0, Counter())
    assert c.pending_ticks == 3 and not c.engage_if_silent(100.0)
    status = wire(mav.MAVLink_modpilot_module_status_message(0, 0, 0, 0, 2, 0, 0, 0, 0, b"m"), (1, 191))
    assert c.new_handovers(status) == 2 and c.new_handovers(status) == 0


# ---------------------------------------------------------------- flight modes
def test_the_vehicle_flies_the_modes_its_aircraft_has_and_manual_always():
    assert vehicle_modes("uav_type1", None) == ("manual", "stabilised", "auto")  # auto: a plan, via the loops
    assert vehicle_modes("f16", None) == ("manual",)  # no stabilised.toml
    with pytest.raises(StabilisedModeUnavailable, match="fly it with --modes manual"):
        vehicle_modes("f16", ("manual", "auto"))
    assert vehicle_modes("uav_type2", ("manual",)) == ("manual",)
    with pytest.raises(ValueError, match="expected 'manual' among them"):
        vehicle_modes("uav_type1", ("stabilised",))
    with pytest.raises(StabilisedModeUnavailable, match="fly it with --modes manual"):
        vehicle_modes("f16", ("manual", "stabilised"))


def test_do_set_mode_is_accepted_for_a_mode_it_flies_and_denied_otherwise():
    svc = ModeService(mav, ("manual", "stabilised"))
    selected = []

    def set_mode(base_mode, custom_mode):
        result, name = svc.request(base_mode, custom_mode)
        selected.append(name)
        return result

    schedule = StreamSchedule(1 / 40, ["gcs"], mav)
    own_ship = CommandService(mav, schedule, {}, lambda stream, link: None, set_mode=set_mode)
    flag = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    for custom_mode, result in [(CustomMode.STABILISED, mav.MAV_RESULT_ACCEPTED), (7, mav.MAV_RESULT_DENIED),
                                (CustomMode.FAILSAFE, mav.MAV_RESULT_DENIED), (CustomMode.MANUAL,
                                                                                mav.MAV_RESULT_ACCEPTED)]:
        (ack,) = own_ship.handle("gcs", command(mav.MAV_CMD_DO_SET_MODE, flag, custom_mode), 0)
        assert (ack.command, ack.result, ack.target_system) == (mav.MAV_CMD_DO_SET_MODE, result, GCS[0])
    assert selected == ["stabilised", None, None, "manual"]
    (ack,) = own_ship.handle("gcs", command(mav.MAV_CMD_DO_SET_MODE, 0, CustomMode.STABILISED), 0)
    assert ack.result == mav.MAV_RESULT_DENIED  # no MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: not one of ours
    assert ModeService(mav, ("manual",)).request(flag, CustomMode.STABILISED) == (mav.MAV_RESULT_DENIED, None)
    target = CommandService(mav, schedule, {}, lambda stream, link: None)  # the target has no modes
    (ack,) = target.handle("gcs", command(mav.MAV_CMD_DO_SET_MODE, flag, CustomMode.STABILISED), 0)
    assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    set_mode_msg = wire(mav.MAVLink_set_mode_message(1, flag, CustomMode.STABILISED))
    ack = svc.set_mode_ack(set_mode_msg, mav.MAV_RESULT_ACCEPTED)
    assert (ack.command, ack.target_system, ack.target_component) == (mav.MAVLINK_MSG_ID_SET_MODE, *GCS)


def test_the_failsafe_flies_its_surfaces_in_any_mode_then_the_selected_mode_returns():
    c = ControlInput(TRIM, (1, 191), failsafe_timeout_s=0.5, lockstep=False)
    assert c.flight_mode == c.world_mode == "manual"  # the default
    c.flight_mode = "stabilised"
    assert c.world_mode == "stabilised"
    assert c.engage_if_silent(1.0) and c.world_mode == "manual" and c.flight_mode == "stabilised"
    c.on_manual_control(manual(), 1.1, Counter())
    assert c.world_mode == "stabilised"


def test_the_heartbeat_shows_the_mode_by_its_arduplane_name():
    from pymavlink import mavutil

    tb = TelemetryBuilder(mav, own(), 0.0)
    stabilised = wire(tb.heartbeat(mav.MAV_STATE_ACTIVE, CustomMode.STABILISED), (1, 1))
    assert mavutil.mode_string_v10(stabilised) == "FBWA" and stabilised.base_mode & mav.MAV_MODE_FLAG_STABILIZE_ENABLED
    manual_hb = wire(tb.heartbeat(mav.MAV_STATE_ACTIVE, CustomMode.MANUAL), (1, 1))
    assert mavutil.mode_string_v10(manual_hb) == "MANUAL"
    assert not manual_hb.base_mode & mav.MAV_MODE_FLAG_STABILIZE_ENABLED
