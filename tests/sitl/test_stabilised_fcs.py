"""The stabilised mode's loops inside JSBSim (aircraft/systems/stabilised.xml) fly as the Python reference.

The reference is ``sitl.stabilised.Stabiliser``, one frame at a time between JSBSim frames
(``fly_reference``): the loops as they ran before they moved into JSBSim's FCS. Both fly the
same recorded stick sequences from the same start, in calm and rough air; the tolerance:

* surface commands within 1e-9 (normalised) at the end of every control period,
* attitude within 1e-9 rad, altitude within 1e-6 m, airspeed within 1e-6 m/s over 60 s.

They differ only by rounding (the sideslip as JSBSim computes it against asin(v / V)).

The sequences (data/stabilised_sticks.json) are the stabilised guidance law's own sticks in
its flights, recorded by ``python -m tests.sitl.test_stabilised_fcs --record``, with a synthetic
sequence that saturates every axis (the anti-windup's branch).
"""
import json
import math
import shutil
import sys
from pathlib import Path

import pytest

from modpilot.aircraft import AIRCRAFT_DIR
from modpilot.mavlink_defs.flight_modes import STABILISED
from modpilot.sitl import AircraftLoadError, Controls, StabilisedModeUnavailable, World
from modpilot.sitl.stabilised import SYSTEM_INCLUDE, Stabiliser, fly_reference, load_gains

DATA = Path(__file__).parent / "data" / "stabilised_sticks.json"
RECORDED = [("uav_type1", "track-any", 11), ("uav_type2", "track-any", 12),
            ("uav_type1", "track-any-rough", 13), ("uav_type2", "approach-any-rough", 14)]
STEPS = 300  # 60 s


def _saturating(k: int) -> Controls:
    """Full stick both ways, pedal and throttle steps: aileron and elevator saturate (the integrators' clamp)."""
    return Controls(1.0 if (k // 25) % 2 else -1.0, 1.0 if (k // 15) % 2 else -1.0, 1.0 if k % 40 < 10 else -0.3,
                    0.2 if k % 60 < 30 else 1.0)


def _sticks(case: str) -> list[Controls]:
    if case == "saturating":
        return [_saturating(k) for k in range(STEPS)]
    return [Controls(*row) for row in json.loads(DATA.read_text())[case]["sticks"]]


def _fly_both(aircraft: str, scenario: str, seed: int, sticks: list[Controls]):
    fcs = World(aircraft, scenario, flight_mode=STABILISED)
    fcs.reset(seed=seed, noise_scale=5.0)
    ref = World(aircraft, scenario)  # manual mode: the reference flies the surfaces itself
    ref.reset(seed=seed, noise_scale=5.0)
    loops = Stabiliser(load_gains(aircraft), 1.0 / ref.fdm.frame_rate_hz)
    worst = {"surface": 0.0, "attitude_rad": 0.0, "alt_m": 0.0, "tas_mps": 0.0}
    held = {"aileron": 0.0, "elevator": 0.0, "rudder": 0.0}  # the largest command the JSBSim loops gave
    for stick in sticks:
        a = fcs.step(stick).own
        fly_reference(ref.fdm, loops, stick, ref.frames_per_step)
        b = ref.fdm.state()
        surfaces = [abs(fcs.fdm[f"fcs/{s}-cmd-norm"] - ref.fdm[f"fcs/{s}-cmd-norm"])
                    for s in ("aileron", "elevator", "rudder")]
        worst["surface"] = max(worst["surface"], *surfaces)
        for name in held:
            held[name] = max(held[name], abs(fcs.fdm[f"fcs/{name}-cmd-norm"]))
        worst["attitude_rad"] = max(worst["attitude_rad"], abs(a.phi_rad - b.phi_rad), abs(a.theta_rad - b.theta_rad),
                                    abs(math.remainder(a.psi_rad - b.psi_rad, 2 * math.pi)))
        worst["alt_m"] = max(worst["alt_m"], abs(a.alt_m - b.alt_m))
        worst["tas_mps"] = max(worst["tas_mps"], abs(a.tas_mps - b.tas_mps))
    return worst, held


@pytest.mark.parametrize("case", [f"{a}/{s}/{seed}" for a, s, seed in RECORDED] + ["saturating"])
def test_the_jsbsim_loops_fly_the_recorded_sticks_as_the_python_reference(case):
    aircraft, scenario, seed = (case.split("/") if case != "saturating" else ("uav_type1", "track", "5"))
    sticks = _sticks(case)
    assert len(sticks) == STEPS
    worst, held = _fly_both(aircraft, scenario, int(seed), sticks)
    assert worst["surface"] < 1e-9 and worst["attitude_rad"] < 1e-9, worst
    assert worst["alt_m"] < 1e-6 and worst["tas_mps"] < 1e-6, worst
    if case == "saturating":  # the flight really met the limits: aileron and elevator held full deflection
        assert held["aileron"] == 1.0 and held["elevator"] == 1.0, held


def test_the_recorded_sticks_move_the_aircraft():
    """The sequences are not trivially neutral: the law banks and pitches in them."""
    for case in (f"{a}/{s}/{seed}" for a, s, seed in RECORDED):
        sticks = _sticks(case)
        assert max(abs(s.aileron_norm) for s in sticks) > 0.2, case
        assert max(s.elevator_norm for s in sticks) - min(s.elevator_norm for s in sticks) > 0.05, case


def test_a_nan_target_is_refused_before_any_frame():
    world = World("uav_type1", "track", flight_mode=STABILISED)
    world.reset(seed=1)
    before = world.fdm["simulation/sim-time-sec"]
    with pytest.raises(ValueError, match="control elevator_norm=nan: expected a finite number"):
        world.step(Controls(0.0, math.nan, 0.0, 0.7))
    assert world.fdm["simulation/sim-time-sec"] == before


def _own_aircraft(tmp_path: Path, xml_edit) -> str:
    """A copy of uav_type1 (with aircraft/systems beside it, as in the checkout), its XML edited."""
    shutil.copytree(AIRCRAFT_DIR / "uav_type1", tmp_path / "uav_type1")
    shutil.copytree(AIRCRAFT_DIR / "systems", tmp_path / "systems")
    xml = tmp_path / "uav_type1" / "uav_type1.xml"
    xml.write_text(xml_edit(xml.read_text()))
    return str(xml)


def test_an_aircraft_whose_xml_lacks_the_system_has_no_stabilised_mode_and_says_what_to_add(tmp_path):
    xml = _own_aircraft(tmp_path, lambda text: text.replace(SYSTEM_INCLUDE, ""))
    world = World(xml, "track")  # manual mode flies as ever
    world.reset(seed=1)
    world.step(Controls(0.1, 0.0, 0.0, 0.7))
    with pytest.raises(StabilisedModeUnavailable, match=r"does not include the stabilised system: add "
                       r'<system file="../systems/stabilised"/> before its <flight_control>'):
        world.set_flight_mode(STABILISED)


def test_a_malformed_system_file_is_a_load_error_naming_the_aircraft(tmp_path):
    xml = _own_aircraft(tmp_path, lambda text: text)
    system = tmp_path / "systems" / "stabilised.xml"
    system.write_text(system.read_text().replace("</channel>", "", 1))
    with pytest.raises(AircraftLoadError, match="uav_type1.xml"):
        World(xml, "track")


def test_a_copied_aircraft_with_the_systems_folder_beside_it_flies_stabilised(tmp_path):
    xml = _own_aircraft(tmp_path, lambda text: text)
    world = World(xml, "track", flight_mode=STABILISED)
    world.reset(seed=1)
    for _ in range(25):
        world.step(Controls(0.5, 0.0, 0.0, 0.7))  # 22.5 deg of bank asked
    assert 15.0 < math.degrees(world.state.own.phi_rad) < 30.0


# ---------------------------------------------------------------- recording the sequences
def record() -> None:  # pragma: no cover - run by hand: python -m tests.sitl.test_stabilised_fcs --record
    from modpilot.training.env import MissionEnv
    from modpilot.training.evaluate import fly_episode, load_pilots

    out = {}
    for aircraft, scenario, seed in RECORDED:
        mission = "approach-hold" if scenario.startswith("approach") else "track-hold"
        module = f"baseline/pursuit-{mission.split('-')[0]}-stabilised"
        env = MissionEnv(aircraft, [mission], scenario=scenario, flight_mode=STABILISED, record=True)
        fly_episode(env, load_pilots([module], aircraft=aircraft), seed)
        rows = env.trajectory[1:STEPS + 1]
        out[f"{aircraft}/{scenario}/{seed}"] = {
            "module": module, "mission": mission, "seed": seed,
            "sticks": [[round(r[k], 6) for k in ("aileron", "elevator", "rudder", "throttle")] for r in rows]}
    DATA.write_text(json.dumps(out, indent=None, separators=(",", ":")) + "\n")
    print(f"wrote {DATA}")


if __name__ == "__main__" and "--record" in sys.argv:
    record()
