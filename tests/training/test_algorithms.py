"""The learners of --algo: each trains, saves its contract, and flies as the companion flies it."""
import json

import numpy as np
import pytest

from modpilot.companion.policy import load_pilot
from modpilot.training.algorithms import algorithm_class
from modpilot.training.config import TrainConfig
from modpilot.training.env import MissionEnv
from modpilot.training.modules import load_model
from modpilot.training.train import train

TINY = dict(aircraft="uav_type1", missions=["track"], net_arch=[32, 32], learning_starts=100, batch_size=64,
            buffer_size=5_000, train_freq=4, checkpoint_every=500, env_steps=400)


@pytest.mark.parametrize("algo, plain_actor", [("tqc", True), ("crossq", False), ("sbx-sac", False),
                                               ("sbx-crossq", False)])
def test_a_contrib_learner_trains_and_its_module_flies(tmp_path, algo, plain_actor):
    if algo.startswith("sbx-"):
        pytest.importorskip("sbx", reason="SBX (JAX) is not a dependency: pip install sbx-rl to test it")
    module = train(TrainConfig(run_dir=str(tmp_path / algo), algo=algo, **TINY), command="test", progress_bar=False)
    contract = json.loads((module / "module.json").read_text())
    assert contract["algo"] == algo and contract["env_steps"] == 400
    assert (module / "actor.pt").exists() is plain_actor  # CrossQ's batch renorm flies from model.zip
    model, _ = load_model(module)
    assert isinstance(model, algorithm_class(algo))
    pilot = load_pilot(module)
    obs, _ = MissionEnv("uav_type1", ["track"]).reset(seed=1)
    expected, _ = model.predict(obs, deterministic=True)
    assert np.allclose(pilot.act(obs), expected, atol=1e-5)


def test_an_unknown_learner_is_refused(tmp_path):
    with pytest.raises(ValueError, match="algo"):
        train(TrainConfig(run_dir=str(tmp_path / "x"), algo="a2c", **TINY), progress_bar=False)


def test_an_sbx_learner_without_sbx_is_refused_with_the_install_command(tmp_path):
    try:
        import sbx  # noqa: F401
        pytest.skip("SBX is installed here")
    except ImportError:
        pass
    with pytest.raises(ValueError, match="pip install sbx-rl"):
        train(TrainConfig(run_dir=str(tmp_path / "x"), algo="sbx-sac", **TINY), progress_bar=False)
    assert not (tmp_path / "x").exists()
