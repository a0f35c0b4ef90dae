import pytest

from modpilot.training.evaluate import evaluate
from tests.tiny import tiny_module


def tiny(folder, mission):
    return tiny_module(folder, mission, env_steps=300)


@pytest.fixture(scope="module")
def module(tmp_path_factory):
    return tiny(tmp_path_factory.mktemp("m"), "track")


def test_eval_is_deterministic_and_reports_both_success_kinds(module):
    a = evaluate([module], episodes=3, seed=7, noise_scale=5.0)
    b = evaluate([module], episodes=3, seed=7, noise_scale=5.0)
    assert a.rows == b.rows
    assert a.min_score <= a.mean_score <= a.max_score
    assert sum(a.reasons.values()) == 3
    assert 0.0 <= a.success_rate <= 1.0 and 0.0 <= a.score_success_rate <= 1.0
    # one episode alone gives the same result as within a batch: order-independent
    c = evaluate([module], episodes=1, seed=8, noise_scale=5.0)
    assert c.rows[0] | {"episode": 1} == a.rows[1]


def test_chain_flies_both_missions_with_one_module_per_phase(module, tmp_path):
    approach = tiny(tmp_path / "approach", "approach")
    report = evaluate([approach, module], episodes=1, seed=1)
    assert report.missions == ["approach", "track"]
    assert report.rows[0]["reason"] in ("success", "crash", "overtake", "timeout")
    with pytest.raises(ValueError, match="no scenario combines"):
        evaluate([module, module], episodes=1)


def _pilot_in_mode(tmp_path, module: str, mission: str, mode: str):
    """A shipped guidance module, copied with its contract naming flight mode ``mode``."""
    import json
    import shutil
    from pathlib import Path

    from modpilot.companion.policy import load_pilot

    folder = tmp_path / f"{module}-{mode}"
    shutil.copytree(Path(__file__).resolve().parents[2] / "modules" / "baseline" / module, folder)
    contract = json.loads((folder / "module.json").read_text())
    (folder / "module.json").write_text(json.dumps({**contract, "flight_mode": mode}))
    if mode == "stabilised":  # the law then commands attitudes: as shares of the vehicle's limits
        with open(folder / "guidance.toml", "a") as toml:
            toml.write("\n[stabilised]\nroll_limit_deg = 45.0\npitch_limit_deg = 15.0\n")
    return load_pilot(folder, mission=mission)


@pytest.mark.slow
def test_each_phase_flies_in_its_pilots_flight_mode(tmp_path):
    from modpilot.companion.missions import load_mission
    from modpilot.training.env import MissionEnv
    from modpilot.training.evaluate import fly_episode

    easy = tmp_path / "approach-easy.toml"  # an approach that succeeds at once: a handover after step 1
    easy.write_text(open(load_mission("approach").source).read().replace("distance_km = 8.0", "distance_km = 100.0"))
    pilots = {(kind, mode): _pilot_in_mode(tmp_path, f"pursuit-{kind}", kind if kind == "track" else str(easy), mode)
              for kind in ("approach", "track") for mode in ("manual", "stabilised")}
    # one pilot: its mode from the first step, whatever the env was built with
    for env_mode, pilot_mode in (("manual", "stabilised"), ("stabilised", "manual")):
        env = MissionEnv("uav_type1", ["track"], flight_mode=env_mode)
        row = fly_episode(env, [pilots["track", pilot_mode]], seed=0)
        assert env.world.flight_mode == pilot_mode and row["steps"] > 1
    # a chain (the companion's ModularPilot): the next module's mode from the handover on
    for first, second in (("manual", "stabilised"), ("stabilised", "manual")):
        env = MissionEnv("uav_type1", [load_mission(str(easy)), load_mission("track")], scenario="approach+track",
                         reference="mission", flight_mode=first)
        row = fly_episode(env, [pilots["approach", first], pilots["track", second]], seed=0)
        assert row["pilot_handovers"] == 1 and env.world.flight_mode == second
