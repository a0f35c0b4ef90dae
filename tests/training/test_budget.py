"""training.budget: the limits count the whole run, the leading one drives the bar, a spent one says how to go on."""
import pytest

from modpilot.training.budget import PlainProgress, Spent, leading, limits, nothing_left, stop_reason
from modpilot.training.config import TrainConfig


def cfg(**budget) -> TrainConfig:
    return TrainConfig(**{"env_steps": 100_000, **budget})


def test_the_limits_are_those_given_and_episodes_replace_env_steps():
    spent = Spent(env_steps=30_000, episodes=12, wall_s=600.0, cpu_s=900.0)
    assert [(lim.option, lim.given, lim.used) for lim in limits(cfg(cpu_minutes=30.0), spent)] == [
        ("--env-steps", 100_000, 30_000), ("--cpu-minutes", 30.0, 15.0)]
    assert [lim.option for lim in limits(cfg(env_steps=None, episodes=50, wall_minutes=20.0), spent)] == [
        "--episodes", "--wall-minutes"]


def test_the_leading_limit_is_the_one_nearest_its_end():
    # 30 % of the env steps but half of the CPU-minutes: the CPU budget stops the run first
    spent = Spent(env_steps=30_000, episodes=12, wall_s=60.0, cpu_s=900.0)
    lead = leading(cfg(cpu_minutes=30.0), spent)
    assert lead.option == "--cpu-minutes" and lead.share == pytest.approx(0.5)
    assert lead.text() == "--cpu-minutes 30: 15.0 of 30 CPU-minutes"
    assert leading(cfg(cpu_minutes=300.0), spent).option == "--env-steps"


def test_stop_reasons_in_dagger_words_and_none_while_budget_is_left():
    fresh = Spent(env_steps=1_000, episodes=2, wall_s=10.0, cpu_s=10.0)
    assert stop_reason(cfg(cpu_minutes=2.0), fresh) is None
    spent = Spent(env_steps=11_201, episodes=9, wall_s=130.0, cpu_s=125.0)
    assert stop_reason(cfg(cpu_minutes=2.0), spent) == "--cpu-minutes 2 spent (2.1 CPU-minutes over the run)"
    assert stop_reason(cfg(env_steps=11_000), spent) == "--env-steps 11000 flown"
    assert stop_reason(cfg(env_steps=None, episodes=9), spent) == "--episodes 9 flown"
    assert stop_reason(cfg(stop_at=0.9, eval_every=100), fresh, best_success=0.92) == "--stop-at 0.9 reached (92%)"
    assert stop_reason(cfg(stop_at=0.9, eval_every=100), fresh, best_success=0.5) is None


def test_a_spent_budget_says_so_in_one_line_with_a_larger_one_for_each_spent_limit():
    spent = Spent(env_steps=11_201, episodes=9, wall_s=130.0, cpu_s=125.0)
    line = nothing_left(cfg(cpu_minutes=2.0), spent)
    assert "\n" not in line
    assert line.startswith("--cpu-minutes 2 spent (2.1 CPU-minutes over the run) before this session: nothing to do.")
    assert "The budget counts the whole run" in line and "(e.g. --cpu-minutes 33)" in line
    both = nothing_left(cfg(env_steps=10_000, cpu_minutes=2.0), spent)
    assert "(e.g. --cpu-minutes 33 --env-steps 20000)" in both  # extending one alone would not continue it
    assert nothing_left(cfg(cpu_minutes=3.0), spent) is None


def test_plain_progress_says_a_line_per_step_of_the_budget_from_where_a_resume_starts():
    lines = []
    plain = PlainProgress(lines.append, every=0.25)
    for share in (0.40, 0.45, 0.49, 0.50, 0.51, 0.80, 1.0):
        plain.budget(share, f"at {share}")
    assert lines == ["training: 50% of the budget (at 0.5)", "training: 80% of the budget (at 0.8)",
                     "training: 100% of the budget (at 1.0)"]
