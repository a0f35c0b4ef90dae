import json
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from modpilot.companion.observation import STATE_SIZE
from modpilot.training.env import MissionEnv
from modpilot.training.sensing import SensorModel


def fly(env, steps=30, seed=3):
    obs, _ = env.reset(seed=seed)
    frames, rewards = [obs[-STATE_SIZE:]], []
    action = np.array([0.1, -0.02, 0.8, 0.0], dtype=np.float32)  # a gentle right turn
    for _ in range(steps):
        obs, reward, *_ = env.step(action)
        frames.append(obs[-STATE_SIZE:])
        rewards.append(reward)
    return np.array(frames), rewards


def test_a_two_step_delay_shows_the_state_of_two_steps_ago_and_judges_the_truth():
    truth, r_truth = fly(MissionEnv("uav_type1", ["track"]))
    late, r_late = fly(MissionEnv("uav_type1", ["track"], sensor=SensorModel(delay_steps=2)))
    assert np.array_equal(late[2:], truth[:-2])  # what the pilot sees is two agent steps old
    assert np.array_equal(late[:3], np.repeat(truth[:1], 3, axis=0))  # nothing before the start
    assert r_late == r_truth  # rewards and mission ends use the true state


def test_noise_moves_the_observation_deterministically_per_seed():
    model = SensorModel(position_noise_m=5.0, altitude_noise_m=5.0, attitude_noise_deg=0.5,
                        target_position_noise_m=30.0)
    truth, r_truth = fly(MissionEnv("uav_type1", ["track"]))
    a, r_a = fly(MissionEnv("uav_type1", ["track"], sensor=model))
    b, _ = fly(MissionEnv("uav_type1", ["track"], sensor=model))
    c, _ = fly(MissionEnv("uav_type1", ["track"], sensor=model), seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, truth)
    assert not np.array_equal(a[1:], c[1:])
    assert r_a == r_truth
    # the target's 30 m of position noise shows in D (scaled by 10 km), a few metres' worth
    assert 0 < np.abs(a[:, 17] - truth[:, 17]).max() * 10_000 < 200


@pytest.mark.parametrize("bad", [{"delay_steps": -1}, {"delay_steps": 1.5}, {"position_noise_m": float("nan")}])
def test_bad_sensor_fields_are_refused(bad):
    with pytest.raises(ValueError, match="sensor"):
        SensorModel(**bad)
    with pytest.raises(ValueError, match="unknown"):
        SensorModel.from_dict({"delay": 1})


# --------------------------------------------------------------------------- one link for env and SITL
GOLDEN = json.loads((Path(__file__).parent / "data" / "sensing_golden.json").read_text())


def sensor_of(expression: str):
    from modpilot.training.sensing import LINK_GRADE, SensorFamily  # noqa: F401 (named in the golden file)

    return eval(expression)


@pytest.mark.parametrize("key", sorted(GOLDEN["flights"]))
def test_the_sensor_settings_fly_as_before_the_link_model_bit_for_bit(key):
    """Numbers recorded from training/sensing.py's own queue and noise, before sitl.link_model replaced them."""
    record = GOLDEN["flights"][key]
    env = MissionEnv("uav_type1", ["track-hold"], reward="task", sensor=sensor_of(record["sensor"]))
    obs, _ = env.reset(seed=record["seed"])
    action = np.array([0.1, -0.02, 0.8, 0.0], dtype=np.float32)
    for _ in range(40):
        obs, *_ = env.step(action)
    own, target = env.seen
    assert repr(env.sensor_used) == record["used"]
    assert obs[-STATE_SIZE:].tolist() == pytest.approx(record["obs_last"], abs=1e-9)  # equal here, to the bit
    assert (own.lat_deg, own.phi_rad, target.lat_deg, target.lon_deg) == pytest.approx((
        record["seen_last_own_lat"], record["seen_last_own_phi"], record["seen_last_tgt_lat"],
        record["seen_last_tgt_lon"]), abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(GOLDEN["law"]))
def test_the_generalist_suites_sensor_conditions_fly_the_same_flights(name):
    from modpilot.training.suite import load_suite
    from modpilot.training.suite_runner import PilotSet, _fly

    suite = load_suite("generalist")
    index = next(i for i, c in enumerate(suite.conditions) if c.name == name)
    _, row = _fly(PilotSet(baseline="pursuit"), suite, index, 0, 50_000 + 1000 * index)
    record = GOLDEN["law"][name]
    assert (row["reason"], row["steps"]) == (record["reason"], record["steps"])
    # the same flight: the same end, step for step; its last digits are the machine's -- the law's track
    # fit is a least-squares solve (numpy -> OpenBLAS, whose kernels differ per CPU), and over noisy
    # telemetry a closed loop of 1,000+ steps carries them to ~1e-4 (measured: 5e-5 on another CPU)
    assert [row[k] for k in ("score", "D_km", "AA_deg", "HCA_deg")] == pytest.approx(
        [record[k] for k in ("score", "D_km", "AA_deg", "HCA_deg")], rel=1e-3)


def test_the_env_shows_own_ship_and_target_late_apart_the_target_at_its_report_rate():
    from modpilot.sitl.link_model import LinkModel

    env = MissionEnv("uav_type1", ["track"], sensor=LinkModel(own_delay_s=0.4, target_delay_s=1.0,
                                                              target_report_hz=1.0))
    check_env(env, warn=False)
    env.reset(seed=2)
    truth, seen = [env.world.state], [env.seen]
    for _ in range(30):
        env.step(np.array([0.05, 0.0, 0.7, 0.0], dtype=np.float32))
        truth.append(env.world.state)
        seen.append(env.seen)
    for k, (own, target) in enumerate(seen):
        assert own == truth[max(0, k - 2)].own  # 0.4 s: two agent steps
        assert target == truth[max(0, (k - 5) // 5 * 5)].target  # 1 s late, a report per second (5 steps)


def test_a_link_family_is_drawn_per_episode_and_recorded_with_the_scenarios_draws():
    from modpilot.sitl.link_spec import parse_link

    family = parse_link({"own_delay_s": [0.0, 1.0], "target_report_hz": [1.0, 2.0], "target_noise_grade": [0, 3]},
                        "test")
    env = MissionEnv("uav_type1", ["track-hold"], reward="task", sensor=family)
    models = []
    for seed in (1, 2, 1):
        env.reset(seed=seed)
        models.append(env.sensor_used)
    assert models[0] == models[2] != models[1]  # from the episode's seed alone
    assert 0.0 <= models[0].own_delay_s <= 1.0 and 1.0 <= models[0].target_report_hz <= 2.0
    env.reset(seed=1)
    drawn = env.link_drawn  # and in info["drawn"] at the end
    assert set(drawn) == {"link.own_delay_s", "link.target_report_hz", "link.target_noise_grade"}
    with pytest.raises(TypeError, match="expected a SensorModel"):
        MissionEnv("uav_type1", ["track"], sensor={"delay_steps": 1})


def test_a_sensor_delay_beyond_what_a_module_holds_is_refused():
    with pytest.raises(ValueError, match=r"delay_steps=6: expected 0\.\.5 agent steps"):
        SensorModel(delay_steps=6)


def test_a_privileged_env_keeps_the_true_states_observation_beside_the_late_one():
    from modpilot.sitl.link_model import LinkModel

    late = MissionEnv("uav_type1", ["track"], sensor=LinkModel(own_delay_s=0.4), privileged=True)
    perfect = MissionEnv("uav_type1", ["track"])
    obs, _ = late.reset(seed=4)
    truth, _ = perfect.reset(seed=4)
    assert np.array_equal(late.truth, truth)
    action = np.array([0.1, 0.0, 0.7, 0.0], dtype=np.float32)
    for _ in range(10):
        obs, *_ = late.step(action)
        truth, *_ = perfect.step(action)
        assert np.array_equal(late.truth, truth)  # the same flight, seen without the link
    assert not np.array_equal(obs, late.truth)  # the pilot's view is 0.4 s behind it
    assert MissionEnv("uav_type1", ["track"]).truth is None  # kept only when asked for


def test_a_link_mix_draws_one_shipped_family_per_flight_from_the_flights_seed():
    from modpilot.training.sensing import LinkMix, load_links

    mix = load_links(["gentle", "degraded"])  # shipped by name: training/links/
    assert isinstance(mix, LinkMix) and len(mix.families) == 2
    env = MissionEnv("uav_type1", ["track-hold"], reward="task", sensor=mix)
    families = set()
    for seed in range(12):
        env.reset(seed=seed)
        families.add(env.link_drawn["link.family"])
        if env.link_drawn["link.family"] == 0:  # gentle: every report, at most 0.4 s late
            assert env.sensor_used.target_report_hz == 0 and env.sensor_used.own_delay_s <= 0.4
        else:
            assert 1.0 <= env.sensor_used.target_report_hz <= 2.0
    assert families == {0, 1}
    env.reset(seed=5)
    first = env.sensor_used
    env.reset(seed=5)
    assert env.sensor_used == first
    with pytest.raises(ValueError, match="at least one"):
        LinkMix(())

