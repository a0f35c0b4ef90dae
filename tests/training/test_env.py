import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from modpilot.companion.missions import load_mission
from modpilot.training.env import MissionEnv


def hands_off(env):
    return np.array([0.0, 0.0, env.world.trim.throttle_norm, 0.0], dtype=np.float32)


@pytest.mark.parametrize("missions", [["track"], ["approach"], ["approach", "track"]])
def test_check_env_passes(missions):
    check_env(MissionEnv("uav_type1", missions), warn=False)


def test_timeout_is_truncation_at_exactly_the_step_limit(tmp_path):
    text = open(load_mission("track").source).read().replace("timeout_steps = 3000", "timeout_steps = 25")
    short = tmp_path / "short.toml"
    short.write_text(text)
    env = MissionEnv("uav_type1", [str(short)])
    env.reset(seed=0)
    for step in range(1, 26):
        _, _, terminated, truncated, info = env.step(hands_off(env))
        if step < 25:
            assert not (terminated or truncated)
    assert truncated and not terminated
    assert info["reason"] == "timeout" and info["steps"] == 25 and info["success"] is False


def test_crash_is_termination_with_the_penalty():
    env = MissionEnv("uav_type1", ["track"], reward="paper", alt_offset_ft=-24_000)  # at 1,000 ft
    env.reset(seed=0)
    dive = np.array([0.0, 0.5, 1.0, 0.0], dtype=np.float32)  # stick forward
    for _ in range(3000):
        _, reward, terminated, truncated, info = env.step(dive)
        if terminated or truncated:
            break
    assert terminated and info["reason"] == "crash"
    assert info["steps"] < 200 and reward < -9.0  # the -10 of Eq. (12) arrives with the last step


def test_same_seed_same_episode_and_noise_changes_the_start():
    env = MissionEnv("uav_type1", ["track"], noise_scale=20.0)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_combined_mission_hands_over_to_tracking(tmp_path):
    # A combined flight whose approach succeeds at once: success zone 100 km.
    text = open(load_mission("approach").source).read().replace("distance_km = 8.0", "distance_km = 100.0")
    easy = tmp_path / "approach.toml"
    easy.write_text(text)
    env = MissionEnv("uav_type1", [str(easy), "track"])
    env.missions[0] = load_mission(easy)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(hands_off(env))
    assert info.get("handover") and env.phase == 1 and not (terminated or truncated)
    assert env.mission.name == "track"


def test_a_mission_variant_combines_as_its_kind():
    env = MissionEnv("uav_type1", ["approach", "track-handover"])
    assert env.world.scenario.name == "approach+track"
    assert [m.name for m in env.missions] == ["approach", "track-handover"]


def test_a_chain_sees_x_y_from_where_its_mission_began(tmp_path):
    """reference='mission': at the handover x, y restart from the UAV's position (as the companion)."""
    from modpilot.companion.observation import INDEX

    easy = tmp_path / "approach-easy.toml"  # succeeds at once: the handover comes on step 1
    easy.write_text(open(load_mission("approach").source).read().replace("distance_km = 8.0", "distance_km = 100.0"))
    after = {}
    for reference in ("flight", "mission"):
        env = MissionEnv("uav_type1", [str(easy), "track"], reference=reference)
        env.reset(seed=0)
        obs, _, _, _, info = env.step(np.array([0.0, 0.0, 0.8, 0.0], dtype=np.float32))
        assert info.get("handover")
        after[reference] = obs.reshape(5, 20)
    x = INDEX["x"]
    assert after["flight"][-1, x] > 1e-4  # 0.2 s of flight north of the flight's start
    assert abs(after["mission"][-1, x]) < 1e-9  # the new mission begins here
    # the history moved with it: the same differences between frames
    assert np.allclose(np.diff(after["flight"][:, x]), np.diff(after["mission"][:, x]))
    with pytest.raises(ValueError, match="expected 'flight'"):
        MissionEnv("uav_type1", ["track"], reference="home")


def test_the_after_success_window_measures_how_the_condition_holds(tmp_path):
    # a track mission whose zone covers the 8 km start: success at the first step, then 2 s more
    text = open(load_mission("track").source).read().replace("distance_km = 2.4", "distance_km = 9.0")
    easy = tmp_path / "easy.toml"
    easy.write_text(text)
    env = MissionEnv("uav_type1", [str(easy)], after_success_s=2.0)
    env.reset(seed=0)
    infos = []
    for _ in range(20):
        _, _, terminated, truncated, info = env.step(hands_off(env))
        infos.append(info)
        if terminated or truncated:
            break
    assert len(infos) == 11 and terminated  # the success step, then 10 steps of 0.2 s
    end = infos[-1]
    assert end["reason"] == "success" and end["after_steps"] == 10 and end["after_reason"] is None
    assert end["hold_share"] == 1.0  # hands-off behind a straight target: still 7.9 km behind, pointing at it
    assert 7_000 < end["closest_after_success_m"] < 8_000
    assert end["time_to_success_s"] == pytest.approx(0.2)
    assert end["fuel_used_kg"] > 0 and end["stick_rate_per_s"] == 0.0


def test_task_reward_failure_costs_more_early_than_late():
    env = MissionEnv("uav_type1", ["track-hold"], scenario="track", reward="task", alt_offset_ft=-24_000)
    env.reset(seed=0)
    dive = np.array([0.0, 0.5, 1.0, 0.0], dtype=np.float32)
    for _ in range(400):
        _, reward, terminated, truncated, info = env.step(dive)
        if terminated or truncated:
            break
    assert info["reason"] == "crash" and reward < -50.0  # Eq. (T2): ~3000 steps were left


def test_a_sensor_family_draws_each_episodes_telemetry_from_its_seed():
    from modpilot.training.sensing import LINK_GRADE, SensorFamily, SensorModel

    family = SensorFamily()
    drawn = [family.draw(np.random.default_rng(s)) for s in range(200)]
    delays = {m.delay_steps for m in drawn}
    assert delays == set(family.delay_steps)
    noisy = [m for m in drawn if not m.perfect and m.position_noise_m > 0]
    assert 0.3 < len(noisy) / len(drawn) < 0.7  # noise_share 0.5
    assert all(m.position_noise_m <= 1.5 * LINK_GRADE.position_noise_m for m in noisy)
    env = MissionEnv("uav_type1", ["track-hold"], reward="task", sensor=family)
    used = []
    for seed in (1, 2, 1):
        env.reset(seed=seed)
        used.append(env.sensor_used)
    assert used[0] == used[2] and isinstance(used[0], SensorModel)  # from the episode's seed alone
    assert any(env.reset(seed=s)[0] is not None and env.sensor_used != used[0] for s in range(3, 12))


def test_the_flight_mode_is_the_worlds_per_episode_and_changes_mid_flight():
    env = MissionEnv("uav_type1", ["track"], flight_mode="stabilised")
    check_env(env, warn=False)
    env.reset(seed=1)
    assert env.world.flight_mode == "stabilised"
    env.set_flight_mode("manual")  # e.g. a chain's next module
    assert env.world.flight_mode == "manual"
    env.reset(seed=1)
    assert env.world.flight_mode == "stabilised"  # every episode starts in the env's mode
    # stabilised: neutral stick holds the wings level and the nose on the horizon, whatever the trim
    for _ in range(25):
        env.step(np.array([0.0, 0.0, env.world.trim.throttle_norm, 0.0], dtype=np.float32))
    own = env.world.state.own
    assert abs(own.phi_rad) < 1e-3 and abs(own.theta_rad) < np.radians(0.3)
    with pytest.raises(ValueError, match="Did you mean 'stabilised'"):
        MissionEnv("uav_type1", ["track"], flight_mode="stabilized")
