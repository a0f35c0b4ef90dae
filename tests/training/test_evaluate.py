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
