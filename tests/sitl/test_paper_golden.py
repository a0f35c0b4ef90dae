"""The paper's scenarios fly exactly as before scenarios became distributions (issue 13).

The numbers in data/paper_golden.json were recorded from the code before the change by
these same procedures: the manoeuvre tables now become segments, the world draws a
scenario before the start noise, and none of it may move a paper flight.
"""
import json
import math
from pathlib import Path

import pytest

from modpilot.sitl import Controls, Manoeuvre, Target, World

GOLDEN = json.loads((Path(__file__).parent / "data" / "paper_golden.json").read_text())
TOL = 1e-9


def controls(i: int, trim: float) -> Controls:
    """A fixed sequence: roll right, neutral, roll left, a push, a throttle step."""
    aileron = 0.2 if i < 20 else (-0.1 if 60 <= i < 70 else 0.0)
    elevator = -0.05 if 100 <= i < 120 else 0.0
    throttle = trim + (0.1 if 150 <= i < 300 else 0.0)
    return Controls(aileron_norm=aileron, elevator_norm=elevator, throttle_norm=throttle)


@pytest.mark.parametrize("key", sorted(GOLDEN["world"]))
def test_paper_scenarios_fly_the_recorded_trajectories(key):
    aircraft, scenario, seed, noise, handover = key.split("/")
    record = GOLDEN["world"][key]
    world = World(aircraft, scenario)
    s = world.reset(seed=int(seed), noise_scale=float(noise))
    assert list(s.own) == pytest.approx(record["start_own"], abs=TOL)
    assert list(s.target) == pytest.approx(record["start_target"], abs=TOL)
    assert world.drawn == {}  # nothing drawn: the generator is left to the noise
    trim = world.trim.throttle_norm
    for i in range(1000):
        if handover != "None" and i == int(handover):
            world.handover()
        s = world.step(controls(i, trim))
        t = str(round(s.time_s))
        if abs(s.time_s - round(s.time_s)) < 1e-9 and t in record["target"]:
            target = [s.target.lat_deg, s.target.lon_deg, s.target.alt_m, s.target.psi_rad]
            own = [s.own.lat_deg, s.own.lon_deg, s.own.alt_m, s.own.psi_rad, s.own.tas_mps, s.own.theta_rad]
            assert target == pytest.approx(record["target"][t], abs=TOL), t
            assert own == pytest.approx(record["own"][t], abs=TOL), t


TARGET_CASES = {
    "s-turn": Manoeuvre("s-turn", start_s=12.0, rate_deg_s=-2.0, reverse_s=25.0),
    "turn-forever": Manoeuvre("turn", start_s=0.0, rate_deg_s=0.7, turn_deg=0.0),
    "turn-left-45": Manoeuvre("turn", start_s=5.0, rate_deg_s=-3.0, turn_deg=45.0),
    "straight": Manoeuvre("straight"),
}


@pytest.mark.parametrize("name", sorted(TARGET_CASES))
def test_manoeuvres_as_segments_fly_the_recorded_target_trajectories(name):
    record = GOLDEN["target"][name]
    target = Target(TARGET_CASES[name])
    target.reset(4.5, 3.5, 7620.0, math.radians(30.0), 91.44)
    for i in range(1, 3001):  # 600 s
        s = target.step(0.2)
        if i % 250 == 0:
            assert list(s) == pytest.approx(record[str(i)], abs=TOL), i
    target.restart_manoeuvre(Manoeuvre("turn", start_s=10.0, rate_deg_s=1.5, turn_deg=90.0))
    for _ in range(500):
        s = target.step(0.2)
    assert list(s) == pytest.approx(record["restart"], abs=TOL)
