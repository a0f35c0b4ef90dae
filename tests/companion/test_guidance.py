"""The classical guidance module kind: loading by contract kind, signs, and real JSBSim flights
(each well under a second: JSBSim flies these aircraft ~4000 agent steps per second)."""
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from modpilot.companion.contract import ModuleError
from modpilot.companion.estimation import Picture, TargetTrack
from modpilot.companion.guidance import (
    DEFAULT_GAINS,
    GuidanceGains,
    GuidancePilot,
    HandsOff,
    load_guidance,
)
from modpilot.companion.modules import load_graph
from modpilot.companion.observation import HISTORY, INDEX, SCALES, STATE_SIZE, ObservationStack
from modpilot.companion.policy import Policy, load_pilot

ROOT = Path(__file__).resolve().parents[2]
BASELINE = ROOT / "modules" / "baseline"
TRACK, APPROACH = BASELINE / "pursuit-track", BASELINE / "pursuit-approach"


def guidance_folder(tmp_path: Path, toml: str, **contract) -> Path:
    folder = tmp_path / "g"
    shutil.copytree(TRACK, folder)
    (folder / "guidance.toml").write_text(toml)
    data = json.loads((folder / "module.json").read_text())
    (folder / "module.json").write_text(json.dumps({**data, **contract}))
    return folder


# ---------------------------------------------------------------------------- loading
def test_load_pilot_dispatches_on_the_contract_kind():
    sac = load_pilot(ROOT / "modules" / "paper" / "module2", aircraft="uav_type1", mission="track")
    assert isinstance(sac, Policy) and sac.contract.kind == "sac"  # a module.json without "kind"
    sac.reset(trim_throttle=0.69)  # a network keeps nothing: a no-op
    track = load_pilot(TRACK, aircraft="uav_type2", mission="track")
    assert isinstance(track, GuidancePilot) and track.mode == "track" and track.name == "pursuit-track"
    assert track.contract.kind == "guidance" and track.contract.aircraft == "any"
    approach = load_pilot(APPROACH, aircraft="uav_type1", mission="approach")
    assert approach.mode == "approach" and approach.gains == DEFAULT_GAINS["approach"]


def test_a_bad_kind_is_refused_with_the_kinds_there_are(tmp_path):
    folder = guidance_folder(tmp_path, 'mode = "track"\n', kind="guidence")
    with pytest.raises(ModuleError, match=r"kind = 'guidence'.*Did you mean 'guidance'.*\('sac', 'guidance', 'residual', 'learned'\)"):
        load_pilot(folder)


def test_guidance_flies_any_aircraft_and_any_mission_of_its_kind():
    assert load_pilot(TRACK, aircraft="f16", mission="track-hold").mode == "track"
    with pytest.raises(ModuleError, match="mode 'track', requested mission 'approach' of kind 'approach'"):
        load_pilot(TRACK, mission="approach")
    with pytest.raises(ModuleError, match="aircraft: module 'uav_type1', requested 'uav_type2'"):
        load_pilot(ROOT / "modules" / "paper" / "module2", aircraft="uav_type2")  # a SAC module keeps its check


def test_guidance_files_are_checked(tmp_path):
    with pytest.raises(ModuleError, match="unknown gain 'bank_maxdeg'. Did you mean 'bank_max_deg'"):
        load_guidance(guidance_folder(tmp_path / "a", 'mode = "track"\n[gains]\nbank_maxdeg = 40\n'))
    with pytest.raises(ModuleError, match="mode = 'chase'"):
        load_guidance(guidance_folder(tmp_path / "b", 'mode = "chase"\n'))
    with pytest.raises(ModuleError, match="gain bank_max_deg = 'x': expected a finite number"):
        load_guidance(guidance_folder(tmp_path / "c", 'mode = "track"\n[gains]\nbank_max_deg = "x"\n'))
    with pytest.raises(ModuleError, match="not a trained actor"):
        Policy(TRACK)
    overridden = load_guidance(guidance_folder(tmp_path / "d", 'mode = "track"\n[gains]\nbank_max_deg = 25\n'))
    assert overridden.gains.bank_max_deg == 25.0 and overridden.gains.standoff_m == GuidanceGains().standoff_m
    assert isinstance(load_guidance(guidance_folder(tmp_path / "e", 'mode = "hands-off"\n')), HandsOff)


def test_the_shipped_modules_hold_the_default_gains_and_chain():
    for folder, mode in ((TRACK, "track"), (APPROACH, "approach")):
        assert load_guidance(folder).gains == DEFAULT_GAINS[mode], f"{folder}/guidance.toml drifted"
    specs = load_graph(BASELINE / "pursuit.toml")
    assert [(s.name, s.mission.name) for s in specs] == [("pursuit-approach", "approach"), ("pursuit-track", "track")]
    assert [load_pilot(s.path).mode for s in specs] == ["approach", "track"]


# ---------------------------------------------------------------------------- signs
def stacked(dx_m: float, dy_m: float, dz_m: float, own_mps: float = 150.0, target_mps: float = 100.0,
            step_s: float = 0.2) -> np.ndarray:
    """Five frames of a UAV flying north, level, and a target flying north at (dx, dy, dz) now."""
    frames = []
    for k in range(HISTORY):
        ago = (HISTORY - 1 - k) * step_s
        raw = np.zeros(STATE_SIZE)
        raw[INDEX["x"]] = -own_mps * ago
        raw[INDEX["z"]] = 7620.0
        raw[INDEX["u"]] = own_mps
        raw[INDEX["dx"]] = dx_m + (own_mps - target_mps) * ago  # the target gained on us
        raw[INDEX["dy"]], raw[INDEX["dz"]] = dy_m, dz_m
        raw[INDEX["D"]] = math.sqrt(raw[INDEX["dx"]] ** 2 + dy_m ** 2 + dz_m ** 2)
        raw[INDEX["ht_minus_psi"]] = math.atan2(dy_m, raw[INDEX["dx"]])
        frames.append(raw / SCALES)
    return np.concatenate(frames).astype(np.float32)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_target_to_the_right_means_stick_right(side):
    pilot = GuidancePilot("track")
    s_x, _, _, rho = pilot.act(stacked(5000.0, side * 2000.0, 0.0))
    assert np.sign(s_x) == side and abs(s_x) > 0.05
    assert abs(rho) < 0.05  # no sideslip, no yaw rate: the damper stays quiet


def test_a_target_above_means_stick_back_and_a_slower_target_close_means_idle():
    pilot = GuidancePilot("track")
    _, s_y, _, _ = pilot.act(stacked(5000.0, 0.0, 300.0))
    assert s_y < -0.02  # stick back: nose up
    pilot.reset(trim_throttle=0.7)
    _, _, tau, _ = pilot.act(stacked(1500.0, 0.0, 0.0))  # 50 m/s faster at 1.5 km
    assert tau == 0.0


def test_reset_clears_what_the_pilot_carried():
    obs = stacked(5000.0, 2000.0, 300.0)
    fresh, used = GuidancePilot("track"), GuidancePilot("track")
    for _ in range(20):
        used.act(obs)
    used.reset(trim_throttle=0.7)
    assert np.array_equal(used.act(obs), fresh.act(obs))


def test_the_target_track_fits_a_turn_and_survives_a_handover_shift():
    """A target turning right at 3 deg/s, 100 m/s, seen from a UAV flying north: the fit gives
    its velocity and turn rate, and a moved reference point (a handover) does not restart it."""
    rate, speed, step = math.radians(3.0), 100.0, 0.2
    stack, track = ObservationStack(), TargetTrack(window_s=6.0, step_s=step)

    def frame(k: int) -> np.ndarray:
        t, heading = k * step, 0.3 + rate * k * step
        tn = 5000.0 + speed / rate * (math.sin(heading) - math.sin(0.3))
        te = speed / rate * (math.cos(0.3) - math.cos(heading))
        raw = np.zeros(STATE_SIZE)
        raw[INDEX["x"]], raw[INDEX["u"]], raw[INDEX["z"]] = 150.0 * t, 150.0, 7620.0
        raw[INDEX["dx"]], raw[INDEX["dy"]] = tn - 150.0 * t, te
        return raw / SCALES

    def update(obs: np.ndarray) -> None:
        track.update(obs.astype(np.float64).reshape(HISTORY, STATE_SIZE) * SCALES)

    update(stack.reset(frame(0)))
    assert len(track.points) == 1 and track.motion()[0].tolist() == [0.0, 0.0]  # no history yet
    for k in range(1, 40):
        update(stack.push(frame(k)))
    heading = 0.3 + rate * 39 * step
    vel, fitted_rate, climb = track.motion()
    # a quadratic over 6 s of an 18 deg arc: ~1 % speed bias, the price of a fit that rejects noise
    assert np.allclose(vel, speed * np.array([math.cos(heading), math.sin(heading)]), atol=1.5)
    assert fitted_rate == pytest.approx(rate, rel=0.05) and climb == pytest.approx(0.0, abs=1e-3)
    stack.push(frame(40))  # the handover step: a new frame, then x, y re-expressed (companion.modules)
    update(stack.move_reference(12_000.0, -3_000.0))
    assert len(track.points) == 31  # the full window kept, not restarted from the stack
    assert track.motion()[1] == pytest.approx(rate, rel=0.05)


# ---------------------------------------------------------------------------- flights
SCENARIO = """name = "test"
[own_ship]
lon_deg = 3.5
lat_deg = 4.5
alt_ft = 25000.0
u_fps = 500.0
heading_deg = 0.0
[target]
range_km = {range_km}
bearing_deg = {bearing_deg}
alt_offset_ft = 0.0
heading_deg = 0.0
speed_fps = 300.0
[target.manoeuvre]
{manoeuvre}
"""


def fly(tmp_path, pilot, mission: str, aircraft: str = "uav_type1", **scenario) -> tuple[dict, object]:
    from modpilot.training.env import MissionEnv

    path = tmp_path / "scenario.toml"
    path.write_text(SCENARIO.format(**scenario))
    env = MissionEnv(aircraft, [mission], scenario=str(path))
    obs, _ = env.reset(seed=0)
    pilot.reset(trim_throttle=env.world.trim.throttle_norm)
    while True:
        obs, _, terminated, truncated, info = env.step(pilot.act(obs))
        if terminated or truncated:
            return info, env


@pytest.mark.parametrize("manoeuvre, aircraft", [
    ('kind = "straight"', "uav_type1"),
    ('kind = "turn"\nstart_s = 20.0\nrate_deg_s = -3.0\nturn_deg = 120.0', "uav_type2"),
])
def test_guidance_tracks_a_target_and_holds_it(tmp_path, manoeuvre, aircraft):
    """track-hold: Eq. 11 and |d^z| < 300 m for 30 s on end, never closer than 500 m."""
    info, _ = fly(tmp_path, load_pilot(TRACK), "track-hold", aircraft, range_km=8.0, bearing_deg=20.0,
                  manoeuvre=manoeuvre)
    assert info["reason"] == "success", info


def test_hands_off_flies_straight_and_level(tmp_path):
    from modpilot.training.env import MissionEnv

    path = tmp_path / "scenario.toml"
    path.write_text(SCENARIO.format(range_km=30.0, bearing_deg=0.0, manoeuvre='kind = "straight"'))
    env = MissionEnv("uav_type1", ["track"], scenario=str(path))
    obs, _ = env.reset(seed=0)
    start = env.world.state.own
    pilot = HandsOff()
    pilot.reset(trim_throttle=env.world.trim.throttle_norm)
    for _ in range(300):  # 60 s of neutral stick and pedal at the trim throttle
        action = pilot.act(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        assert not (terminated or truncated)
    assert action.tolist() == [0.0, 0.0, np.float32(env.world.trim.throttle_norm), 0.0]
    own = env.world.state.own
    assert abs(own.alt_m - start.alt_m) < 10.0 and abs(math.degrees(own.phi_rad)) < 0.5
    assert abs(math.degrees(own.psi_rad - start.psi_rad)) < 0.5


def test_a_graph_pairing_a_module_with_a_mission_of_another_kind_is_refused(tmp_path):
    graph = tmp_path / "bad.toml"
    baseline = Path(__file__).resolve().parents[2] / "modules" / "baseline"
    graph.write_text(f'[[modules]]\nname = "a"\npath = "{baseline / "pursuit-approach"}"\nmission = "track"\n')
    with pytest.raises(ModuleError, match="made for missions.*approach.*'track'"):
        load_graph(graph)
    graph.write_text(f'[[modules]]\nname = "t"\npath = "{baseline / "pursuit-track"}"\nmission = "track-hold"\n')
    assert load_graph(graph)[0].mission.name == "track-hold"  # a sustained variant of its kind flies


def test_the_law_in_the_stabilised_mode_commands_attitude_as_a_share_of_the_vehicles_limits():
    from modpilot.training.env import MissionEnv

    manual = load_pilot("baseline/pursuit-track")
    stabilised = load_pilot("baseline/pursuit-track-stabilised")
    assert (manual.flight_mode, stabilised.flight_mode) == ("manual", "stabilised")
    env = MissionEnv("uav_type1", ["track-hold"], reward="task", flight_mode="stabilised")
    obs, _ = env.reset(seed=7)
    stabilised.reset(trim_throttle=env.world.trim.throttle_norm)
    for _ in range(150):
        action = stabilised.act(obs)
        assert action[3] == 0.0  # the vehicle coordinates the turn
        obs, _, terminated, truncated, _ = env.step(action)
        assert not (terminated or truncated)
    # flown by the vehicle's inner loops, the law's bank command is the bank: within a few degrees
    bank_cmd_deg = float(action[0]) * 45.0
    assert abs(bank_cmd_deg - np.degrees(env.world.state.own.phi_rad)) < 5.0


def test_a_stabilised_law_without_the_vehicles_limits_is_refused(tmp_path):
    folder = guidance_folder(tmp_path, 'mode = "track"\n')
    data = json.loads((folder / "module.json").read_text())
    data["flight_mode"] = "stabilised"
    (folder / "module.json").write_text(json.dumps(data))
    with pytest.raises(ModuleError, match=r"\[stabilised\] roll_limit_deg and pitch_limit_deg"):
        load_pilot(folder)


def test_a_law_that_does_not_fly_tracks_what_was_flown_instead_of_winding_up():
    """DAgger's teacher labels a student's flight: bumpless tracking keeps its integrators where
    the flown actions put them (GuidancePilot.track), not at their limits."""
    from modpilot.training.env import MissionEnv

    def shadow(tracking: bool) -> np.ndarray:
        env = MissionEnv("uav_type1", ["track-hold"], reward="task")
        obs, _ = env.reset(seed=11)
        law = load_pilot("baseline/pursuit-track")
        law.reset(trim_throttle=env.world.trim.throttle_norm)
        flown = np.array([0.0, 0.0, 0.45, 0.0], dtype=np.float32)  # hands-off at a low throttle flies instead
        labels = []
        for _ in range(300):
            labels.append(law.act(obs))
            if tracking:
                law.track(flown)
            obs, *_ = env.step(flown)
        return np.array(labels)

    wound, tracked = shadow(False), shadow(True)
    # untracked, the pitch loop's integrator runs to its limit against a flight path it never controls
    assert abs(wound[-100:, 1]).min() > 0.5
    # tracked, its commands stay those of a loop that had been flying: near the flown stick
    assert abs(tracked[-100:, 1]).max() < 0.1


def test_tracking_its_own_action_changes_nothing():
    from modpilot.training.env import MissionEnv

    env = MissionEnv("uav_type1", ["track-hold"], reward="task")
    obs, _ = env.reset(seed=12)
    a, b = load_pilot("baseline/pursuit-track"), load_pilot("baseline/pursuit-track")
    for law in (a, b):
        law.reset(trim_throttle=env.world.trim.throttle_norm)
    for _ in range(100):
        action = a.act(obs)
        assert np.allclose(action, b.act(obs), atol=1e-6)
        if 0.0 < action[2] < 1.0 and abs(action[0]) < 1.0 and abs(action[1]) < 1.0:
            b.track(action)
        obs, *_ = env.step(action)


def test_a_straight_line_climb_fit_is_less_noisy_over_noisy_altitude_reports():
    rng = np.random.default_rng(0)
    climbs = {1: [], 2: []}
    for _ in range(200):
        noise = rng.normal(0.0, 30.0, 61)  # ADS-B grade altitude noise, 12 s of reports
        for degree in (1, 2):
            track = TargetTrack(12.0, 0.2, climb_degree=degree)
            track.points.extend(np.array([100.0 * 0.2 * k, 0.0, 7620.0 + 2.0 * 0.2 * k + n])  # 2 m/s climb
                                for k, n in enumerate(noise))
            climbs[degree].append(track.motion()[2])
    assert abs(np.mean(climbs[1]) - 2.0) < 0.5  # unbiased for a steady climb ...
    assert np.std(climbs[1]) < 0.4 * np.std(climbs[2])  # ... and far steadier than a quadratic's end slope


def test_the_altitude_filter_smooths_the_altitude_difference_and_is_off_by_default(tmp_path):
    sharp = load_guidance(TRACK)
    assert (sharp.gains.altitude_filter_s, sharp.gains.target_climb_fit_degree) == (0.0, 2.0)
    folder = tmp_path / "smooth"
    shutil.copytree(TRACK, folder)
    text = (folder / "guidance.toml").read_text().replace("altitude_filter_s = 0.0", "altitude_filter_s = 5.0")
    (folder / "guidance.toml").write_text(text)
    smooth = load_guidance(folder)
    level = {}
    for pilot in (sharp, smooth):
        pilot.reset()
        level[pilot] = pilot.act(stacked(1500.0, 0.0, 0.0, own_mps=100.0))[1]  # no speed surplus to climb off
    # the target's report jumps 30 m up (ADS-B noise): the filtered law answers with a fraction of the pull-up
    up_sharp, up_smooth = (level[p] - float(p.act(stacked(1500.0, 0.0, 30.0, own_mps=100.0))[1]) for p in (sharp, smooth))
    assert up_sharp > 0.0 and 0.0 < up_smooth < 0.3 * up_sharp


def _with_gain(tmp_path, source: Path, name: str, line: str, value: str) -> Path:
    folder = tmp_path / name
    shutil.copytree(source, folder)
    text = (folder / "guidance.toml").read_text()
    assert line in text
    (folder / "guidance.toml").write_text(text.replace(line, value))
    return folder


def gust(obs: np.ndarray, w_mps: float) -> np.ndarray:
    """``obs`` with a vertical gust in its newest frame: the body velocity's w jumps by ``w_mps``."""
    out = obs.copy()
    out[(HISTORY - 1) * STATE_SIZE + INDEX["w"]] += w_mps / SCALES[INDEX["w"]]
    return out


@pytest.mark.parametrize("module", ["pursuit-approach-stabilised", "pursuit-track-stabilised"])
def test_the_pitch_filter_hands_a_gust_a_fraction_of_the_pitch_command(tmp_path, module):
    shipped = load_guidance(BASELINE / module)
    assert shipped.gains.pitch_filter_s > 0.0 and load_guidance(TRACK).gains.pitch_filter_s == 0.0  # manual: off
    line = f"pitch_filter_s = {shipped.gains.pitch_filter_s:.1f}"
    sharp = load_guidance(_with_gain(tmp_path, BASELINE / module, "sharp", line, "pitch_filter_s = 0.0"))
    level = stacked(1500.0 if "track" in module else 6000.0, 0.0, 0.0, own_mps=100.0)
    change = {}
    for pilot in (sharp, shipped):
        pilot.reset(trim_throttle=0.7)
        for _ in range(50):  # settled on the level picture
            before = float(pilot.act(level)[1])
        change[pilot] = float(pilot.act(gust(level, 10.0))[1]) - before  # s_y = -pitch / limit
    # a 10 m/s updraft tilts the body velocity ~6 deg: the law without the filter asks for that much
    # more pitch at once, the filtered law for a step's share of it
    assert abs(change[sharp]) > 0.2 and abs(change[shipped]) < 0.25 * abs(change[sharp])


@pytest.mark.slow
def test_the_pitch_filter_lets_an_approach_in_severe_turbulence_hold_eq5(tmp_path):
    # the robust suite's approach in 50-80 kt wind and severe turbulence, seed 63003 (its fourth flight):
    # without the filter the pitch command follows every gust, |theta| < 5 deg never holds for 10 s inside
    # 8 km, and the UAV passes the target; the shipped stabilised approach holds it and succeeds
    from modpilot.training.suite import load_suite
    from modpilot.training.suite_runner import PilotSet, _fly

    suite = load_suite("robust")
    index = next(i for i, c in enumerate(suite.conditions) if c.name.startswith("approach: wind 50-80 kt"))
    shipped = BASELINE / "pursuit-approach-stabilised"
    sharp = _with_gain(tmp_path, shipped, "sharp", "pitch_filter_s = 2.0", "pitch_filter_s = 0.0")
    rows = {folder.name: _fly(PilotSet(modules=(str(folder),), aircraft="uav_type1"), suite, index, 3, 63003)[1]
            for folder in (sharp, shipped)}
    assert rows["sharp"]["reason"] == "overtake"
    assert rows[shipped.name]["reason"] == "success" and rows[shipped.name]["D_km"] < 8.0


@pytest.mark.parametrize("line", ["pitch_filter_s = 0.0", "altitude_filter_s = 0.0"])
def test_a_negative_filter_time_constant_is_refused(tmp_path, line):
    folder = _with_gain(tmp_path, TRACK, "bad", line, line.replace("0.0", "-1.0"))
    with pytest.raises(ModuleError, match=line.split()[0] + r" = -1.0: expected a time constant >= 0 s"):
        load_guidance(folder)


def test_a_climb_fit_degree_other_than_one_or_two_is_refused(tmp_path):
    folder = tmp_path / "bad"
    shutil.copytree(TRACK, folder)
    text = (folder / "guidance.toml").read_text().replace("target_climb_fit_degree = 2.0", "target_climb_fit_degree = 3.0")
    (folder / "guidance.toml").write_text(text)
    with pytest.raises(ModuleError, match="expected 1 .* or 2"):
        load_guidance(folder)


def test_the_predictor_moves_both_aircraft_on_by_their_delays_and_is_off_by_default(tmp_path):
    assert (load_guidance(TRACK).gains.own_lead_s, load_guidance(TRACK).gains.target_lead_s) == (0.0, 0.0)
    # a tail chase, 150 m/s behind a 100 m/s target, both flying north: 1 s of target delay puts it
    # 100 m farther on, 0.5 s of own delay puts us 75 m farther on -- 25 m more range in all
    obs = stacked(3000.0, 0.0, 0.0)
    pic = Picture(obs, TargetTrack(6.0, 0.2))
    before = pic.rel.copy()
    pic.predict(own_lead_s=0.5, target_lead_s=1.0)
    assert pic.rel[0] - before[0] == pytest.approx(1.0 * 100.0 - 0.5 * 150.0, abs=1.0)
    assert pic.rel[1] == pytest.approx(before[1]) and pic.distance == pytest.approx(float(np.linalg.norm(pic.rel)))
    # the law flown with it sees the target farther ahead and closes faster than without it
    folder = tmp_path / "predictor"
    shutil.copytree(TRACK, folder)
    text = (folder / "guidance.toml").read_text().replace("own_lead_s = 0.0", "own_lead_s = 0.5")
    (folder / "guidance.toml").write_text(text.replace("target_lead_s = 0.0", "target_lead_s = 1.0"))
    plain, predicting = load_guidance(TRACK), load_guidance(folder)
    throttle = {}
    for pilot in (plain, predicting):
        pilot.reset()
        throttle[pilot] = float(pilot.act(stacked(1800.0, 0.0, 0.0, own_mps=100.0))[2])
    assert throttle[predicting] > throttle[plain]


@pytest.mark.parametrize("value", [-0.5, 6.0])
def test_a_predictor_lead_outside_zero_to_five_seconds_is_refused(tmp_path, value):
    folder = tmp_path / "bad"
    shutil.copytree(TRACK, folder)
    text = (folder / "guidance.toml").read_text().replace("target_lead_s = 0.0", f"target_lead_s = {value}")
    (folder / "guidance.toml").write_text(text)
    with pytest.raises(ModuleError, match=r"target_lead_s = .*expected 0 to 5 s"):
        load_guidance(folder)


def test_the_weave_turns_wider_while_the_closure_flown_runs_above_the_braking_curve(tmp_path):
    """150 m/s behind a 100 m/s target 2 km ahead: the braking curve allows 24.5 m/s of closure
    (sqrt(2 x 0.3 x (2000 - 1000))); the offset's geometry asks acos((100 + 24.5) / 150) = 34 deg
    off the line of sight, but 50 m/s are being flown -- more than the curve + 5 m/s: the stabilised
    module turns 90 deg off (docs/guidance.md, "Its weave in a tailwind"); the margin 0 turns 34."""
    shipped = load_guidance(BASELINE / "pursuit-track-stabilised")
    assert (shipped.gains.weave_closure_margin_mps, shipped.gains.weave_closure_offset_deg) == (5.0, 90.0)
    folder = tmp_path / "off"
    shutil.copytree(BASELINE / "pursuit-track-stabilised", folder)
    text = (folder / "guidance.toml").read_text()
    (folder / "guidance.toml").write_text(text.replace("weave_closure_margin_mps = 5.0", "weave_closure_margin_mps = 0.0"))
    off = load_guidance(folder)

    def offset_deg(pilot, own_mps):
        pilot.reset()
        obs = stacked(2000.0, 0.0, 0.0, own_mps=own_mps)
        return abs(math.degrees(pilot._guide(Picture(obs, pilot._track)).heading))  # the LOS is north

    assert offset_deg(off, 150.0) == pytest.approx(34.3, abs=1.0)
    assert offset_deg(shipped, 150.0) == pytest.approx(90.0, abs=0.5)
    # 129 m/s: weaving (4.5 m/s over the curve at the target's speed), 29 m/s flown, within 5 of the
    # curve -- the geometry's offset, acos(124.5 / 129) = 15 deg, for both
    slower = offset_deg(shipped, 129.0)
    assert slower == pytest.approx(offset_deg(off, 129.0), abs=1e-6)
    assert slower == pytest.approx(15.2, abs=1.0)
    folder_bad = tmp_path / "bad"
    shutil.copytree(folder, folder_bad)
    (folder_bad / "guidance.toml").write_text(text.replace("weave_closure_offset_deg = 90.0", "weave_closure_offset_deg = 200.0"))
    with pytest.raises(ModuleError, match="weave_closure_offset_deg = 200.0: expected 0 to 180"):
        load_guidance(folder_bad)


def test_a_copied_graph_flies_the_shipped_modules_it_names(tmp_path):
    from modpilot.companion.modules import load_graph
    from modpilot.modules import MODULES_DIR

    copy = tmp_path / "mine.toml"
    copy.write_text((MODULES_DIR / "type1.toml").read_text())  # its paths are relative to modules/
    shipped = load_graph(MODULES_DIR / "type1.toml")
    assert [s.path for s in load_graph(copy)] == [s.path for s in shipped]
    copy.write_text('[[modules]]\nname = "x"\npath = "nowhere/at-all"\nmission = "track-hold"\n')
    with pytest.raises(ModuleError, match="relative to the graph file"):
        load_graph(copy)
