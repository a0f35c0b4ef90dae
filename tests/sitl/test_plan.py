"""sitl.plan: which items a fixed wing at altitude accepts, and when each is reached (pure geometry, no JSBSim)."""
import math

import pytest

from modpilot.mavlink_defs import modpilot as mav
from modpilot.sitl.plan import (LOITER_RADIUS_M, WP_RADIUS_M, PlanItem, PlanProgress, check_item, offset_ne_m)
from modpilot.sitl.target import offset_lat_lon_deg

HOME = (47.0, 8.0, 600.0)
MISSION = mav.MAV_FRAME_MISSION


def _at(north_m, east_m):
    return offset_lat_lon_deg(HOME[0], HOME[1], 0.0, north_m, east_m)


def _point(command, north_m, east_m, alt_m=3000.0, **params):
    lat, lon = _at(north_m, east_m)
    return PlanItem(command, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=alt_m, **params)


@pytest.mark.parametrize("item, result", [
    (_point(mav.MAV_CMD_NAV_WAYPOINT, 5000, 0), mav.MAV_MISSION_ACCEPTED),
    (PlanItem(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=MISSION), mav.MAV_MISSION_ACCEPTED),
    (PlanItem(mav.MAV_CMD_DO_CHANGE_SPEED, frame=MISSION, param1=1.0, param2=-1.0), mav.MAV_MISSION_ACCEPTED),
    (PlanItem(mav.MAV_CMD_DO_FOLLOW, frame=MISSION, param1=2.0), mav.MAV_MISSION_ACCEPTED),
    (_point(mav.MAV_CMD_NAV_LOITER_TURNS, 0, 0, param1=1.5, param3=-1500.0), mav.MAV_MISSION_ACCEPTED),
    (PlanItem(mav.MAV_CMD_NAV_TAKEOFF), mav.MAV_MISSION_UNSUPPORTED),
    (PlanItem(mav.MAV_CMD_NAV_LAND), mav.MAV_MISSION_UNSUPPORTED),
    (_point(mav.MAV_CMD_NAV_WAYPOINT, 0, 0, frame=MISSION), mav.MAV_MISSION_UNSUPPORTED_FRAME),
    (PlanItem(mav.MAV_CMD_DO_FOLLOW, frame=mav.MAV_FRAME_BODY_FRD, param1=2.0), mav.MAV_MISSION_UNSUPPORTED_FRAME),
    (PlanItem(mav.MAV_CMD_NAV_WAYPOINT, x=int(-91e7), z=3000.0), mav.MAV_MISSION_INVALID_PARAM5_X),
    (_point(mav.MAV_CMD_NAV_WAYPOINT, 0, 0, alt_m=16_000.0), mav.MAV_MISSION_INVALID_PARAM7),
    # relative to home: 600 m of home + -500 m is below the lowest the aircraft fly
    (_point(mav.MAV_CMD_NAV_WAYPOINT, 0, 0, alt_m=-500.0), mav.MAV_MISSION_INVALID_PARAM7),
    (_point(mav.MAV_CMD_NAV_WAYPOINT, 0, 0, frame=mav.MAV_FRAME_GLOBAL_INT, alt_m=100.0), mav.MAV_MISSION_INVALID_PARAM7),
    (_point(mav.MAV_CMD_NAV_WAYPOINT, 0, 0, param2=-5.0), mav.MAV_MISSION_INVALID_PARAM2),
    (_point(mav.MAV_CMD_NAV_LOITER_TIME, 0, 0, param1=float("nan")), mav.MAV_MISSION_INVALID_PARAM1),
    (_point(mav.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, param3=300.0), mav.MAV_MISSION_INVALID_PARAM3),
    (PlanItem(mav.MAV_CMD_DO_CHANGE_SPEED, frame=MISSION, param1=3.0, param2=100.0), mav.MAV_MISSION_INVALID_PARAM1),
])
def test_each_item_is_accepted_or_refused_with_the_result_that_names_why(item, result):
    assert check_item(item, HOME[2]) == result


def _fly(progress, track, dt_s=1.0):
    """Fly ``track`` (north, east metres from home, one point per dt_s): every (time, seq) reached."""
    out = []
    for k, (n, e) in enumerate(track):
        out += [(k * dt_s, seq) for seq in progress.step(k * dt_s, *_at(n, e))]
    return out


def test_a_waypoint_is_reached_within_its_radius_or_once_past_its_line():
    wp = _point(mav.MAV_CMD_NAV_WAYPOINT, 10_000, 0)
    hit = PlanProgress((wp, _point(mav.MAV_CMD_NAV_LOITER_UNLIM, 0, 0)), HOME)
    hit.set_active(True)
    assert _fly(hit, [(100.0 * k + 50.0, 0) for k in range(120)]) == [(95.0, 0)]  # 9,550 m: inside WP_RADIUS_M
    assert WP_RADIUS_M == 500.0 and hit.current == 1 and not hit.complete
    wide = PlanProgress((wp,), HOME)
    wide.set_active(True)
    # 2 km to the side, never within the radius: reached as it crosses the line through the point square to the
    # leg from where the item began (0, 2000) -- 400 m north of the point there
    assert _fly(wide, [(100.0 * k + 50.0, 2000.0) for k in range(120)]) == [(104.0, 0)]
    assert wide.complete  # the last item: the plan is done
    paused = PlanProgress((wp,), HOME)
    assert _fly(paused, [(100.0 * k, 0) for k in range(120)]) == []  # not in AUTO: nothing is reached


def _circle(radius_m, seconds, speed_mps=120.0, centre=(0.0, 0.0), clockwise=True):
    rate = speed_mps / radius_m * (1 if clockwise else -1)
    return [(centre[0] + radius_m * math.cos(rate * t), centre[1] + radius_m * math.sin(rate * t))
            for t in range(seconds)]


def test_loiters_count_their_time_and_turns_once_on_the_circle():
    approach = [(-20_000.0 + 200.0 * k, 0.0) for k in range(90)]  # from 20 km south to 2 km south of the centre
    timed = PlanProgress((_point(mav.MAV_CMD_NAV_LOITER_TIME, 0, 0, param1=60.0),), HOME)
    timed.set_active(True)
    got = _fly(timed, approach + _circle(LOITER_RADIUS_M, 120))
    # on the circle (within radius + 500 m) at 20 km - 3.5 km = 82.5 s: step 83; 60 s later
    assert got == [(143.0, 0)]
    turns = PlanProgress((_point(mav.MAV_CMD_NAV_LOITER_TURNS, 0, 0, param1=2.0, param3=-1500.0),), HOME)
    turns.set_active(True)
    lap_s = 2 * math.pi * 1500.0 / 120.0  # 78.5 s a turn
    got = _fly(turns, _circle(1500.0, 200, clockwise=False))
    assert len(got) == 1 and got[0][0] == pytest.approx(2 * lap_s, abs=1.5)
    forever = PlanProgress((_point(mav.MAV_CMD_NAV_LOITER_UNLIM, 0, 0),), HOME)
    forever.set_active(True)
    assert _fly(forever, _circle(LOITER_RADIUS_M, 600)) == [] and forever.current == 0


def test_do_items_are_reached_at_once_but_a_follow_waits_for_its_pilot_and_a_return_ends_at_home():
    plan = (PlanItem(mav.MAV_CMD_DO_CHANGE_SPEED, frame=MISSION, param2=140.0),
            PlanItem(mav.MAV_CMD_DO_FOLLOW, frame=MISSION, param1=2.0),
            PlanItem(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=MISSION))
    p = PlanProgress(plan, HOME)
    p.set_active(True)
    assert _fly(p, [(30_000.0, 0.0)] * 5) == [(0.0, 0)] and p.speed_mps == 140.0 and p.current == 1
    assert p.follow_done() == [1] and p.current == 2 and p.follow_done() == []  # only a follow in flight
    assert p.point() == HOME
    inbound = [(30_000.0 - 200.0 * k, 0.0) for k in range(200)]
    assert _fly(p, inbound) == [(133.0, 2)] and p.complete  # 3,500 m from home: on its loiter circle
    assert offset_ne_m(*HOME[:2], *_at(1000.0, -2000.0)) == pytest.approx((1000.0, -2000.0), abs=0.5)
