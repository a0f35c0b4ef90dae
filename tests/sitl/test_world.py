import math

import pytest

from modpilot.companion.geometry import relative_geometry
from modpilot.sitl import Controls, ScenarioError, World, load_scenario
from modpilot.sitl.state import FT_TO_M


def fly(world, seed, noise_scale, steps=150, aileron=0.0):
    s = world.reset(seed=seed, noise_scale=noise_scale)
    states = [s]
    for i in range(steps):
        s = world.step(Controls(aileron_norm=aileron if i < 20 else 0.0,
                                throttle_norm=world.trim.throttle_norm))
        states.append(s)
    return states


def test_same_seed_sequence_on_fresh_worlds_is_bit_for_bit():
    plan = [(3, 5.0), (4, 0.0), (3, 5.0)]
    runs = []
    for _ in range(2):
        world = World("uav_type1", "track")
        runs.append([fly(world, seed, scale, aileron=0.2) for seed, scale in plan])
    assert runs[0] == runs[1]  # dataclass equality: every float of every state


def test_same_seed_again_in_a_used_world_agrees_to_a_nanometre():
    world = World("uav_type1", "track")
    first = fly(world, 7, 3.0)
    fly(world, 8, 10.0)
    again = fly(world, 7, 3.0)
    assert first[0].own.lat_deg == again[0].own.lat_deg
    worst_m = max(abs(a.own.alt_m - b.own.alt_m) for a, b in zip(first, again))
    assert worst_m < 1e-6


def test_noise_scale_zero_is_the_nominal_start_and_seeds_differ_with_noise():
    world = World("uav_type1", "approach")
    a = world.reset(seed=1, noise_scale=0.0)
    b = world.reset(seed=2, noise_scale=0.0)
    assert a.own.lat_deg == b.own.lat_deg and a.own.alt_m == b.own.alt_m
    c = world.reset(seed=1, noise_scale=100.0)
    d = world.reset(seed=2, noise_scale=100.0)
    assert c.own.lat_deg != d.own.lat_deg
    # Table 4: latitude noise +-0.0002 deg per unit of N
    assert abs(c.own.lat_deg - 4.5) <= 0.0002 * 100 + 1e-9
    assert abs(c.own.alt_m - a.own.alt_m) <= 5.0 * 100 * FT_TO_M + 1e-6


def test_mission_2_noise_moves_body_velocities():
    world = World("uav_type1", "track")
    nominal = world.reset(seed=5, noise_scale=0.0).own
    noisy = world.reset(seed=5, noise_scale=50.0).own
    du_fps = (noisy.u_mps - nominal.u_mps) / FT_TO_M
    assert -0.1 * 50 - 1e-6 <= du_fps <= 2.0 * 50 + 1e-6 and du_fps != 0.0
    assert abs(noisy.v_mps) / FT_TO_M <= 0.2 * 50 + 1e-6


def test_scenarios_place_the_target_as_the_paper_says():
    world = World("uav_type1", "approach")
    s = world.reset(seed=0)
    g = relative_geometry(s.own, s.target)
    assert g.distance_m == pytest.approx(70_000.0, rel=1e-3)
    world = World("uav_type1", "track")
    s = world.reset(seed=0)
    g = relative_geometry(s.own, s.target)
    assert g.distance_m == pytest.approx(8_000.0, rel=1e-3)
    assert math.degrees(g.aspect_angle_rad) < 0.1  # dead astern


def test_clock_counts_control_periods():
    world = World("uav_type2", "track", control_period_s=0.2)
    assert world.frames_per_step == 24
    world.reset(seed=0)
    for _ in range(50):
        s = world.step(Controls(throttle_norm=world.trim.throttle_norm))
    assert s.time_s == pytest.approx(10.0, abs=1e-12)
    assert s.own.time_s == pytest.approx(10.0, abs=1e-9)
    assert s.target.time_s == pytest.approx(10.0, abs=1e-9)
    with pytest.raises(ValueError, match="control_period_s"):
        World("uav_type2", "track", control_period_s=0.013)


def test_handover_starts_the_targets_next_manoeuvre():
    world = World("uav_type1", "approach+track")
    world.reset(seed=0)
    neutral = Controls(throttle_norm=world.trim.throttle_norm)
    for _ in range(100):
        s = world.step(neutral)
    assert s.target.psi_rad == 0.0
    world.handover()
    for _ in range(200):  # 40 s: the turn starts 30 s after the handover
        s = world.step(neutral)
    assert math.degrees(s.target.psi_rad) == pytest.approx(15.0, abs=0.5)


def test_scenario_errors_name_the_file_and_field(tmp_path):
    with pytest.raises(ScenarioError, match="Did you mean 'approach'"):
        load_scenario("aproach")
    text = (load_scenario("track").source and open(load_scenario("track").source).read())
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("speed_fps", "speed_kts"))
    with pytest.raises(ScenarioError, match=r"bad.toml.*target.speed"):
        load_scenario(bad)
    bad.write_text(text.replace("alt_ft = 25000.0", 'alt_ft = "high"'))
    with pytest.raises(ScenarioError, match=r"own_ship.alt_ft.*expected a number"):
        load_scenario(bad)
    bad.write_text(text.replace("u_fps = [-0.1, 2.0]", "u_fps = [2.0, -0.1]"))
    with pytest.raises(ScenarioError, match="noise.u_fps"):
        load_scenario(bad)
    bad.write_text(text.replace("alt_ft = 25000.0", "alt_ft = -100.0"))
    with pytest.raises(ScenarioError, match="alt_m"):
        load_scenario(bad)


def test_the_handover_start_spans_what_mission_1_hands_over_in():
    """track-handover: Mission 2's start with noise over Mission 1's success envelope (Eq. 5)."""
    world = World("uav_type1", "track-handover")
    alts, headings = [], []
    for seed in range(12):
        s = world.reset(seed=seed, noise_scale=10.0)
        g = relative_geometry(s.own, s.target)
        alts.append(g.dz_m)
        headings.append(math.degrees((s.own.psi_rad + math.pi) % (2 * math.pi) - math.pi))
        assert 7.0 < g.distance_m / 1000 < 8.5
    assert max(abs(a) for a in alts) > 150 and max(abs(a) for a in alts) < 400 + 5  # ±1300 ft at N = 10
    assert max(abs(h) for h in headings) > 8 and max(abs(h) for h in headings) <= 20.5
    nominal = world.reset(seed=0, noise_scale=0.0)
    assert abs(nominal.own.psi_rad) < 1e-6 and abs(nominal.own.alt_m - 25000 * FT_TO_M) < 1.0
