"""The shipped point module (companion.plan_flight) flies a plan's position items to the vehicle's own acceptance
(sitl.plan), with real JSBSim in the stabilised mode: waypoints, timed and counted loiters both ways, the return
home, and the climbs and turns between them without losing height."""
import math

import pytest

from modpilot.companion.action import action_to_stick
from modpilot.companion.geometry import relative_geometry
from modpilot.companion.observation import ObservationStack, state_vector
from modpilot.companion.plan_flight import item_target
from modpilot.companion.policy import load_pilot
from modpilot.mavlink_defs import modpilot as mav
from modpilot.sitl import Controls, World
from modpilot.sitl.plan import LOITER_RADIUS_M, PlanItem, PlanProgress
from modpilot.sitl.target import offset_lat_lon_deg


def _ahead(own, bearing_deg, distance_m, home):
    """A point ``distance_m`` from ``home`` at ``bearing_deg`` off the own-ship's heading."""
    b = own.psi_rad + math.radians(bearing_deg)
    lat, lon = offset_lat_lon_deg(home[0], home[1], 0.0, distance_m * math.cos(b), distance_m * math.sin(b))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


def _fly(aircraft, items_of, seconds, seed=0):
    world = World(aircraft, "track", flight_mode="stabilised")
    state = world.reset(seed=seed)
    own = state.own
    home = (own.lat_deg, own.lon_deg, own.alt_m)
    progress = PlanProgress(tuple(items_of(own, home)), home)
    progress.set_active(True)
    pilot, stack = load_pilot("baseline/point-stabilised"), ObservationStack()  # the shipped module
    pilot.reset(trim_throttle=world.trim.throttle_norm)
    reached, lowest, first = [], own.alt_m, True
    for _ in range(int(seconds / world.control_period_s)):
        item = progress.items[progress.current]
        kind = {mav.MAV_CMD_NAV_WAYPOINT: "waypoint", mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: "return"}.get(
            item.command, "loiter")
        radius = item.loiter_radius_m if item.command != mav.MAV_CMD_NAV_RETURN_TO_LAUNCH else LOITER_RADIUS_M
        virtual = item_target(kind if not progress.complete else "loiter", progress.point(), radius,
                              item.param3 >= 0.0, own)
        vector = state_vector(own, relative_geometry(own, virtual), home[0], home[1])
        obs = stack.reset(vector) if first else stack.push(vector)
        first = False
        state = world.step(Controls(**action_to_stick(pilot.act(obs))._asdict()))
        own = state.own
        lowest = min(lowest, own.alt_m)
        reached += [(round(world.time_s), seq) for seq in progress.step(world.time_s, own.lat_deg, own.lon_deg)]
        if progress.complete:
            break
    return reached, progress, home, lowest, own


@pytest.mark.parametrize("aircraft", ["uav_type1", "uav_type2"])
def test_waypoints_loiters_and_the_return_fly_to_the_vehicles_acceptance(aircraft):
    def plan(own, home):
        rel = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        return [PlanItem(mav.MAV_CMD_NAV_WAYPOINT, rel, x=_ahead(own, 70, 10_000, home)[0],
                         y=_ahead(own, 70, 10_000, home)[1], z=300.0),  # a turn and a climb of 300 m
                PlanItem(mav.MAV_CMD_NAV_LOITER_TIME, rel, param1=60.0, x=_ahead(own, -30, 15_000, home)[0],
                         y=_ahead(own, -30, 15_000, home)[1], z=0.0),
                PlanItem(mav.MAV_CMD_NAV_LOITER_TURNS, rel, param1=1.0, param3=-4000.0,
                         x=_ahead(own, 150, 12_000, home)[0], y=_ahead(own, 150, 12_000, home)[1], z=-300.0),
                PlanItem(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, mav.MAV_FRAME_MISSION)]

    reached, progress, home, lowest, own = _fly(aircraft, plan, seconds=1500)
    assert [seq for _, seq in reached] == [0, 1, 2, 3] and progress.complete, reached
    assert lowest > home[2] - 600.0  # no dive: the lowest item is 300 m below home
    times = [t for t, _ in reached]
    assert times[1] - times[0] > 60  # the timed loiter held its minute (after arriving on its circle)
