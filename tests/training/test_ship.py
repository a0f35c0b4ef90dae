"""Shipping a module: the actor alone, its card, its evaluation."""
import pytest
import json

from modpilot.companion.policy import Policy
from modpilot.cli import main
from tests.tiny import tiny_module


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_ship_module_writes_a_small_module_with_its_card(tmp_path):
    run = tmp_path / "run"
    tiny_module(run, "track", env_steps=3200)  # track episodes end by 3000 steps: at least one
    out = tmp_path / "modules" / "tracker"
    assert main(["ship-module", str(run), str(out), "--title", "type 1, tracking", "--episodes", "2"]) == 0
    assert {p.name for p in out.iterdir()} == {"module.json", "actor.pt", "episodes.csv", "training_curve.png",
                                                "eval.json", "MODEL_CARD.md"}
    assert (out / "actor.pt").stat().st_size < 100_000  # 32x32 here; 256x256 is ~350 kB
    card = (out / "MODEL_CARD.md").read_text()
    report = json.loads((out / "eval.json").read_text())
    assert report["episodes"] == 2 and len(report["rows"]) == 2
    assert "# tracker: type 1, tracking" in card and "command: `test`" in card
    assert f"{report['success_rate']:.0%}" in card and "training_curve.png" in card
    policy = Policy(out)  # the shipped folder flies (no model.zip in it)
    assert policy._actor is not None and policy.contract.missions == ["track"]
