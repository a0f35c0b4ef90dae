"""Residual modules: a trained correction over a base pilot, trained, saved, loaded and flown."""
import json

import numpy as np
import pytest

from modpilot.companion.policy import load_pilot
from modpilot.companion.residual import DEFAULT_SCALE, ResidualPilot
from modpilot.training.config import TrainConfig
from modpilot.training.env import MissionEnv
from modpilot.training.evaluate import evaluate
from modpilot.training.residual_env import ResidualEnv
from modpilot.training.train import train

BASE = "modules/baseline/pursuit-track"


def test_a_zero_correction_flies_exactly_the_base_and_the_scale_bounds_the_authority():
    env = MissionEnv("uav_type1", ["track"])
    obs, _ = env.reset(seed=2)
    base, twin = load_pilot(BASE), load_pilot(BASE)
    zero = ResidualPilot(twin, lambda o: np.zeros(4), scale=[0.3, 0.3, 0.2, 0.2])
    base.reset(trim_throttle=0.7)
    zero.reset(trim_throttle=0.7)
    for _ in range(20):
        a, b = base.act(obs), zero.act(obs)
        assert np.array_equal(a, b)
        obs, *_ = env.step(a)
    full = ResidualPilot(load_pilot(BASE), lambda o: np.full(4, 5.0), scale=[0.3, 0.3, 0.2, 0.2])
    full.reset(trim_throttle=0.7)
    plain = load_pilot(BASE)
    plain.reset(trim_throttle=0.7)
    moved = full.act(obs) - plain.act(obs)
    assert np.all(moved <= np.array([0.3, 0.3, 0.2, 0.2]) + 1e-6)  # clipped to [-1, 1], then scaled
    with pytest.raises(ValueError, match="scale"):
        ResidualPilot(plain, lambda o: np.zeros(4), scale=[0.1, -0.1, 0.0, 0.0])


def test_the_env_trains_on_the_command_the_module_flies():
    """ResidualEnv's step and ResidualPilot's act combine base and correction alike (companion.residual.combine)."""
    correction = np.array([0.8, -2.0, 0.5, -0.3], dtype=np.float32)  # one axis beyond [-1, 1]: clipped alike
    trained = ResidualEnv(MissionEnv("uav_type1", ["track"]), BASE, DEFAULT_SCALE)
    flown, pilot = MissionEnv("uav_type1", ["track"]), ResidualPilot(load_pilot(BASE), lambda o: correction,
                                                                      DEFAULT_SCALE)
    obs_t, _ = trained.reset(seed=4)
    obs_f, _ = flown.reset(seed=4)
    pilot.reset(trim_throttle=flown.world.trim.throttle_norm)
    for _ in range(15):
        assert np.array_equal(obs_t, obs_f)
        obs_t, *_ = trained.step(correction)
        obs_f, *_ = flown.step(pilot.act(obs_f))
    assert np.array_equal(obs_t, obs_f)
    assert TrainConfig().residual_scale == list(DEFAULT_SCALE)  # what trains by default is what flies by default


@pytest.mark.slow
def test_a_residual_module_trains_ships_self_contained_and_flies(tmp_path):
    cfg = TrainConfig(run_dir=str(tmp_path / "run"), missions=["track-hold"], reward="task", env_steps=400,
                      residual_over=BASE, net_arch=[32, 32], learning_starts=100, batch_size=64, buffer_size=5_000,
                      eval_every=200, eval_episodes=1, checkpoint_every=500)
    module = train(cfg, command="test", progress_bar=False)
    contract = json.loads((module / "module.json").read_text())
    assert contract["kind"] == "residual"
    assert (module / "residual.toml").is_file() and (module / "base" / "guidance.toml").is_file()
    assert (tmp_path / "run" / "best" / "base" / "module.json").is_file()
    pilot = load_pilot(module)
    assert isinstance(pilot, ResidualPilot)
    report = evaluate([module], episodes=1, seed=3, noise_scale=0.0, missions=["track-hold"], scenario="track")
    assert report.rows[0]["reason"] in ("success", "crash", "overtake", "near_miss", "timeout")
