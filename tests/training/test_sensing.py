import numpy as np
import pytest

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
