"""Learned modules: network.pt saved and loaded, the contract checked, loaded by kind."""
import json

import numpy as np
import pytest
import torch

from modpilot.companion.contract import Contract, ModuleError, write_contract
from modpilot.companion.features import EgoFeatures
from modpilot.companion.learned import NETWORK_FILE, LearnedPilot, Network, build_network
from modpilot.companion.policy import load_pilot
from modpilot.training.env import MissionEnv


def _module(folder, features="ego-v1", flight_mode="manual", inputs=EgoFeatures.size):
    folder.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(0)
    net = build_network(inputs, [16, 16])
    Network(net, "ego-v1", [16, 16], np.zeros(inputs), np.ones(inputs)).save(folder / NETWORK_FILE)
    write_contract(folder, Contract(aircraft="uav_type1", missions=["track-hold"], reward="task", kind="learned",
                                    algo="dagger", features=features, flight_mode=flight_mode))
    return folder


def _flight_actions(pilot, seed=5, steps=30):
    env = MissionEnv("uav_type1", ["track-hold"], reward="task")
    obs, _ = env.reset(seed=seed)
    pilot.reset(trim_throttle=env.world.trim.throttle_norm)
    actions = []
    for _ in range(steps):
        action = pilot.act(obs)
        actions.append(action)
        obs, *_ = env.step(action)
    env.close()
    return np.array(actions)


def test_a_learned_module_loads_by_kind_and_flies_the_same_after_a_reload(tmp_path):
    folder = _module(tmp_path / "m")
    pilot = load_pilot(folder)
    assert isinstance(pilot, LearnedPilot) and pilot.flight_mode == "manual"
    first = _flight_actions(pilot)
    again = _flight_actions(load_pilot(folder))
    assert np.array_equal(first, again)
    assert first[:, 2].min() >= 0.0 and first[:, 2].max() <= 1.0  # squashed into the action box
    assert np.abs(first[:, [0, 1, 3]]).max() <= 1.0
    assert pilot.last_inference_s > 0


def test_a_network_of_other_features_or_width_is_refused(tmp_path):
    with pytest.raises(ModuleError, match="trained on features 'ego-v1', module.json says 'ego-v2'"):
        load_pilot(_module(tmp_path / "a", features="ego-v2"))
    with pytest.raises(ModuleError, match="takes 12 inputs"):
        load_pilot(_module(tmp_path / "b", inputs=12))


def test_a_contract_naming_an_unknown_flight_mode_names_the_choices(tmp_path):
    folder = _module(tmp_path / "m")
    data = json.loads((folder / "module.json").read_text())
    data["flight_mode"] = "stabilized"
    (folder / "module.json").write_text(json.dumps(data))
    with pytest.raises(ModuleError, match=r"flight_mode = 'stabilized'.*Did you mean 'stabilised'"):
        load_pilot(folder)


def test_missing_or_corrupt_weights_say_so(tmp_path):
    folder = _module(tmp_path / "m")
    (folder / NETWORK_FILE).write_bytes(b"not a network")
    with pytest.raises(ModuleError, match="corrupt network"):
        load_pilot(folder)
    (folder / NETWORK_FILE).unlink()
    with pytest.raises(ModuleError, match="has no network.pt"):
        load_pilot(folder)


def test_an_ensemble_averages_its_members_and_refuses_what_does_not_fit(tmp_path):
    from modpilot.companion.learned import Ensemble, load_network

    inputs = EgoFeatures.size
    members = []
    for seed in (0, 1):
        torch.manual_seed(seed)
        members.append(Network(build_network(inputs, [16, 16]), "ego-v1", [16, 16], np.zeros(inputs), np.ones(inputs)))
    ensemble = Ensemble(members)
    ensemble.save(tmp_path / NETWORK_FILE)
    again = load_network(tmp_path / NETWORK_FILE)
    x = np.linspace(-1.0, 1.0, inputs)
    alone = [m.act(x) for m in members]
    assert np.allclose(again.act(x), np.mean(alone, axis=0)) and not np.allclose(alone[0], alone[1])
    with pytest.raises(ModuleError, match="expected one network"):
        Network.load(tmp_path / NETWORK_FILE)
    other = Network(build_network(12, [16]), "ego-v2", [16], np.zeros(12), np.ones(12))
    with pytest.raises(ModuleError, match="share one feature set"):
        Ensemble([members[0], other])
    with pytest.raises(ModuleError, match="at least 2"):
        Ensemble(members[:1])
    torch.save({"format": 7}, tmp_path / "odd.pt")
    with pytest.raises(ModuleError, match="network format 7.*reads 1 \\(a network\\) and 2 \\(an ensemble\\)"):
        load_network(tmp_path / "odd.pt")


def test_a_handover_starts_a_learned_module_at_the_trim_and_a_law_at_the_held_throttle(tmp_path):
    """An approach closing at idle hands over at 0.06 throttle: the law carries it on (bumpless), the
    network sees the flight's trim, as at the start of every flight it trained on."""
    from modpilot.companion.features import _NAMES_V1

    pilot = load_pilot(_module(tmp_path / "m"))
    pilot.reset(trim_throttle=0.62, held_throttle=0.06)
    x = pilot.features(np.zeros(100)) * EgoFeatures.scales
    assert x[_NAMES_V1["trim_throttle"]] == pytest.approx(0.62)
    assert [a[2] for a in pilot.features._actions] == pytest.approx([0.62] * len(pilot.features._actions))
    law = load_pilot("baseline/pursuit-track")
    law.reset(trim_throttle=0.62, held_throttle=0.06)
    assert law.trim_throttle == pytest.approx(0.06)
    law.reset(trim_throttle=0.62)
    assert law.trim_throttle == pytest.approx(0.62)


@pytest.mark.slow
def test_the_link_student_handed_over_by_the_learned_approach_tracks_instead_of_diving():
    """The generalist suite's chain, seed 76000: handed over at 0.06 throttle as its trim, type2-track-link
    dived 1 km below the target at full throttle and timed out; started at the trim it tracks."""
    from modpilot.training.evaluate import evaluate

    report = evaluate(["learned/type2-approach", "learned/type2-track-link"], episodes=1, seed=76000,
                      noise_scale=10.0, scenario="approach+track-any", missions=["approach-hold", "track-hold"],
                      aircraft="uav_type2")
    row = report.rows[0]
    assert row["handover"] and row["reason"] == "success", row
    assert abs(row["dz_m"]) < 300.0
