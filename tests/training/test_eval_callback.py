"""Training with deterministic evaluations (best/, --stop-at) and learning from a teacher first."""
import csv
import json

import pytest

from modpilot.training.config import TrainConfig
from modpilot.training.eval_callback import EVAL_SEED
from modpilot.training.train import train

TINY = dict(aircraft="uav_type1", net_arch=[32, 32], learning_starts=100, batch_size=64, buffer_size=20_000,
            train_freq=4, checkpoint_every=500)


@pytest.mark.slow
def test_evaluations_are_logged_the_best_is_kept_and_stop_at_stops(tmp_path):
    cfg = TrainConfig(run_dir=str(tmp_path / "run"), missions=["track-hold"], reward="task", env_steps=5_000,
                      eval_every=300, eval_episodes=1, stop_at=1.0, imitate="modules/baseline/pursuit-track",
                      demo_episodes=1, critic_warmup_steps=20, ent_coef="auto_0.05", **TINY)
    module = train(cfg, command="test", progress_bar=False)
    run = tmp_path / "run"
    rows = list(csv.DictReader((run / "evaluations.csv").open()))
    assert rows[0]["env_steps"] == "0"  # the first evaluation: the cloned actor, before any SAC update
    assert [int(r["evaluation"]) for r in rows] == list(range(1, len(rows) + 1))
    assert all(int(b["env_steps"]) - int(a["env_steps"]) >= 300 for a, b in zip(rows, rows[1:]))
    assert all(int(r["episodes"]) == 1 for r in rows)
    # CPU time the process used (user + system), the teacher's part included: grows, never above
    # what two cores could give in the run's wall time
    cpu = [float(r["process_cpu_minutes"]) for r in rows]
    assert cpu == sorted(cpu) and cpu[0] > 0
    assert all(c <= 2 * float(r["wall_s"]) / 60 + 0.01 for c, r in zip(cpu, rows))
    best = json.loads((run / "best" / "evaluation.json").read_text())
    assert best["success"] == max(float(r["success"]) for r in rows) and best["seeds"] == [EVAL_SEED, EVAL_SEED]
    assert (run / "best" / "actor.pt").stat().st_size > 0
    imitation = json.loads((run / "imitation.json").read_text())
    assert imitation["episodes"] == 1 and imitation["teacher_successes"] == 1 and imitation["transitions"] > 100
    assert cpu[0] >= imitation["cpu_seconds"] / 60 - 0.01  # the imitation's CPU counts as training's
    progress = json.loads((run / "checkpoint" / "progress.json").read_text())
    if any(float(r["success"]) >= 1.0 for r in rows):  # --stop-at 1.0 reached: training stopped early
        assert progress["env_steps"] < 5_000
    else:
        assert progress["env_steps"] == 5_000
    contract = json.loads((module / "module.json").read_text())
    assert contract["init_from"] == "modules/baseline/pursuit-track"
    assert contract["hyperparameters"]["stop_at"] == 1.0


@pytest.mark.parametrize("bad, message", [
    (dict(stop_at=0.9), "needs evaluations"),
    (dict(stop_at=1.5, eval_every=100), "success share"),
    (dict(eval_every=-1), "eval_every"),
    (dict(imitate="modules/baseline/pursuit-track", init_from="modules/paper/module2"), "choose one"),
])
def test_bad_evaluation_settings_are_refused_before_anything_is_written(tmp_path, bad, message):
    cfg = TrainConfig(run_dir=str(tmp_path / "run"), missions=["track-hold"], **bad)
    with pytest.raises(ValueError, match=message):
        train(cfg, progress_bar=False)
    assert not (tmp_path / "run").exists()
