"""The missions as Gymnasium envs: made by id as others' scripts make them, and trained through SB3."""
import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO

import modpilot.training  # noqa: F401 -- registers modpilot/*
from modpilot.training.registration import MISSION_IDS, env_id


def test_every_mission_has_an_id_and_the_options_pass_through():
    assert {env_id(name) for name in MISSION_IDS} <= set(gym.registry)
    env = gym.make("modpilot/TrackHold-v0", aircraft="uav_type2", scenario="track-any-rough",
                   flight_mode="stabilised")
    inner = env.unwrapped
    assert inner.aircraft == "uav_type2" and inner.world.flight_mode == "stabilised"
    assert inner.world.scenario.name == "track-any-rough" and inner.missions[0].name == "track-hold"
    obs, _ = env.reset(seed=3)
    assert obs.shape == env.observation_space.shape == (100,)
    obs2, reward, terminated, truncated, _ = env.step(env.action_space.sample())
    assert np.isfinite(reward) and not (terminated or truncated) and not np.array_equal(obs, obs2)


def test_the_module_path_form_imports_the_registration_itself():
    env = gym.make("modpilot.training:modpilot/Approach-v0")
    assert env.unwrapped.missions[0].name == "approach"


@pytest.mark.slow
def test_sb3_ppo_trains_a_few_steps_on_an_env_made_by_id_and_make_vec_steps_it():
    env = gym.make("modpilot/TrackHold-v0", aircraft="uav_type1", flight_mode="stabilised")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [16]},
                seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(128)
    assert model.num_timesteps == 128
    assert any(not np.array_equal(a.numpy(), b.detach().numpy()) for a, b in zip(before, model.policy.parameters()))
    vec = gym.make_vec("modpilot/TrackHold-v0", num_envs=2, vectorization_mode="sync", flight_mode="stabilised")
    obs, _ = vec.reset(seed=5)
    assert obs.shape == (2, 100) and not np.array_equal(obs[0], obs[1])
    obs, rewards, *_ = vec.step(vec.action_space.sample())
    assert rewards.shape == (2,)
    vec.close()
