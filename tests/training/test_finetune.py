"""--algo ppo --init-from a learned student (training.finetune): PPO starts exactly at the student, the critic
warms up with the actor held, the anchor decays, a cut run resumes to the weights of a run never stopped, and
an anchor or a student that cannot work is refused in one line."""
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from modpilot.companion.contract import read_contract, resolve_module
from modpilot.companion.learned import Network
from modpilot.training.config import PpoSettings, TrainConfig
from modpilot.training.finetune import AnchoredPPO, FeatureObservation, student_pilot
from modpilot.training.ppo import make_envs, new_model
from modpilot.training.train import run_training

STUDENT = "learned/type1-track"


def _config(run: Path, steps: int = 256, **ppo) -> TrainConfig:
    settings = dict(n_steps=64, batch_size=64, n_epochs=2, log_std_init=-2.5, critic_warmup_steps=128,
                    anchor_weight=5.0, anchor_half_life_steps=1000)
    settings.update(ppo)
    return TrainConfig(algo="ppo", missions=["track-hold"], scenario="track-any", flight_mode="stabilised",
                       curriculum=False, reward="success", init_from=STUDENT, net_arch=[32, 32], envs=2,
                       env_steps=steps, eval_every=0, learning_rate=1e-3, ppo=PpoSettings(**settings),
                       run_dir=str(run))


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    cfg = _config(tmp_path_factory.mktemp("run"))
    cfg.validate()
    envs = make_envs(cfg)
    yield new_model(cfg, envs, Path(cfg.run_dir))
    envs.close()


def test_the_actor_starts_as_the_student_and_flies_as_its_network(model):
    folder = resolve_module(STUDENT)
    student = Network.load(folder / "network.pt")
    obs = model.env.reset()
    assert obs.shape == (2, student.inputs)  # the student's features, not the 100 observation values
    ours = model.policy.mean_action(torch.as_tensor(obs)).detach().numpy()
    theirs = np.stack([student.act(x) for x in obs])
    assert np.abs(ours - theirs).max() < 1e-6
    assert np.abs(model.predict(obs, deterministic=True)[0] - theirs).max() < 1e-6
    pilot = student_pilot(model, read_contract(folder))  # what the evaluations fly: the exported network
    assert np.abs(pilot.network.act(obs[0]) - theirs[0]).max() < 1e-6
    assert torch.exp(model.policy.log_std).max().item() == pytest.approx(np.exp(-2.5), rel=1e-6)


def test_the_critic_warms_up_alone_then_the_anchor_decays(model):
    actor = [p.detach().clone() for p in model.policy.actor_parameters()]
    critic = [p.detach().clone() for p in model.policy.mlp_extractor.value_net.parameters()]
    model.learn(128)  # the warm-up: the critic learns, the actor is held
    assert all(torch.equal(a, p) for a, p in zip(actor, model.policy.actor_parameters()))
    assert any(not torch.equal(c, p) for c, p in zip(critic, model.policy.mlp_extractor.value_net.parameters()))
    model.learn(128, reset_num_timesteps=False)
    assert any(not torch.equal(a, p) for a, p in zip(actor, model.policy.actor_parameters()))
    assert model.anchor_weight_at(128) == 0.0 and model.anchor_weight_at(129) == pytest.approx(5.0, rel=1e-2)
    assert model.anchor_weight_at(1128) == pytest.approx(2.5)
    # the anchor is the student as it began, whatever the actor became
    folder = resolve_module(STUDENT)
    obs = model.env.reset()
    start = Network.load(folder / "network.pt")
    anchor = model.policy.anchor_action(torch.as_tensor(obs)).numpy()
    assert np.abs(anchor - np.stack([start.act(x) for x in obs])).max() < 1e-6


@pytest.mark.slow
def test_a_cut_fine_tuning_resumes_to_the_weights_of_a_run_never_stopped(tmp_path):
    quiet = dict(log=lambda _line: None)
    whole = run_training(_config(tmp_path / "whole", 384), "test", **quiet)
    run_training(_config(tmp_path / "cut", 128), "test", **quiet)  # stopped inside the warm-up
    resumed = run_training(_config(tmp_path / "cut", 384), "test", **quiet)
    a = AnchoredPPO.load(whole.module / "model.zip", device="cpu").policy.state_dict()
    b = AnchoredPPO.load(resumed.module / "model.zip", device="cpu").policy.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    contract = json.loads((whole.module / "module.json").read_text())
    assert contract["kind"] == "learned" and contract["algo"] == "ppo" and contract["features"] == "ego-v2"
    assert contract["hyperparameters"]["ppo"]["anchor_weight"] == 5.0
    shipped = Network.load(whole.module / "network.pt")  # the module flies the fine-tuned actor
    model = AnchoredPPO.load(whole.module / "model.zip", device="cpu")
    x = np.linspace(-1.0, 1.0, shipped.inputs)
    assert np.abs(shipped.act(x) - model.predict(x.astype(np.float32), deterministic=True)[0]).max() < 1e-6


@pytest.mark.parametrize("change, match", [
    (dict(anchor_weight=-1.0), "anchor_weight=-1.0: expected >= 0"),
    (dict(critic_warmup_steps=-5), "critic_warmup_steps=-5"),
])
def test_an_anchor_that_cannot_work_is_refused(tmp_path, change, match):
    with pytest.raises(ValueError, match=match):
        _config(tmp_path / "r", **change).validate()
    assert not (tmp_path / "r").exists()


def test_a_student_of_another_mission_or_flight_mode_is_refused(tmp_path):
    cfg = _config(tmp_path / "r")
    cfg.flight_mode = "manual"
    with pytest.raises(ValueError, match="flies in the stabilised mode, this run in manual"):
        cfg.validate()
    cfg = _config(tmp_path / "r")
    cfg.init_from = "learned/type1-approach"
    with pytest.raises(ValueError, match="a module of mission"):
        cfg.validate()
    cfg = _config(tmp_path / "r", critic_warmup_steps=10)
    cfg.init_from = None
    with pytest.raises(ValueError, match="for fine-tuning a learned student"):
        cfg.validate()


def test_the_feature_view_records_the_clipped_action_it_flew():
    from modpilot.training.registration import mission_env

    env = FeatureObservation(mission_env("track-hold", flight_mode="stabilised"), "ego-v2")
    x, _ = env.reset(seed=3)
    assert x.shape == env.observation_space.shape
    env.step(np.array([5.0, -5.0, 2.0, 0.0], np.float32))  # outside the box: flown and remembered clipped
    assert np.all(np.abs(env.features._actions[-1][:2]) <= 1.0)
    env.close()


def test_a_residual_ppo_starts_flying_exactly_its_base(tmp_path):
    from modpilot.companion.policy import load_pilot
    from modpilot.training.residual_env import residual_pilot

    base = "baseline/pursuit-track-stabilised"
    cfg = TrainConfig(algo="ppo", missions=["track-hold"], scenario="track-any", flight_mode="stabilised",
                      curriculum=False, reward="success", residual_over=base, net_arch=[16, 16], envs=2,
                      env_steps=128, eval_every=0, ppo=PpoSettings(n_steps=64, batch_size=64), run_dir=str(tmp_path))
    cfg.validate()
    assert cfg.kind == "residual"
    envs = make_envs(cfg)
    try:
        model = new_model(cfg, envs, tmp_path)
        obs = envs.reset()
        assert np.all(model.predict(obs, deterministic=True)[0] == 0.0)  # a zero correction
        ours, law = residual_pilot(model, cfg.residual_over, cfg.residual_scale), load_pilot(cfg.residual_over)
        ours.reset(trim_throttle=0.7)
        law.reset(trim_throttle=0.7)
        assert np.array_equal(ours.act(obs[0]), law.act(obs[0]))
    finally:
        envs.close()
    with pytest.raises(ValueError, match="residual_over and init_from"):
        TrainConfig(**{**cfg.__dict__, "init_from": STUDENT}).validate()


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_training_curve_compares_runs_by_their_evaluations(tmp_path):
    import subprocess
    import sys

    header = "evaluation,env_steps,wall_s,cpu_minutes,process_cpu_minutes,episodes,success,crash,overtake," \
             "near_miss,timeout,time_to_success_s,best\n"
    for name, second in (("a", "0.5"), ("b", "0.9")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "evaluations.csv").write_text(
            header + "1,0,10,1,1,50,0.78,0,1,1,1,200,True\n" + f"2,200000,900,30,30,50,{second},0,1,1,1,190,False\n")
    out = subprocess.run([sys.executable, "-m", "modpilot", "training-curve", "--evaluations", str(tmp_path / "a"),
                          str(tmp_path / "b"), "--labels", "kick", "naive", "--baseline", "law", "0.84",
                          "--out", str(tmp_path / "c.png")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "| naive | 2 | 200,000 | 0.50 | 90% |" in out.stdout and (tmp_path / "c.png").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "modpilot", "training-curve", "--evaluations", str(tmp_path / "a"),
                          "--labels", "x", "y"], capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "2 label(s) for 1 run(s)" in bad.stderr


def test_the_critic_learns_at_its_own_rate(tmp_path):
    cfg = _config(tmp_path / "r", critic_learning_rate=1e-3)
    cfg.learning_rate = 1e-5
    cfg.validate()
    envs = make_envs(cfg)
    try:
        model = new_model(cfg, envs, tmp_path)
        model.learn(64)
        actor, critic = model.policy.optimizer.param_groups
        assert actor["lr"] == 1e-5 and critic["lr"] == 1e-3
        ids = {id(p) for p in critic["params"]}
        assert all(id(p) in ids for p in model.policy.mlp_extractor.value_net.parameters())
        assert not any(id(p) in ids for p in model.policy.anchor.parameters())
    finally:
        envs.close()
