"""modpilot.progress.TrainingProgress: a bar towards the budget on a terminal, plain lines when piped."""
import gc
import io

from rich.console import Console

from modpilot.progress import INTERRUPTED_EXIT, TrainingProgress, interrupted


def test_on_a_terminal_the_bar_follows_the_budget_share_and_an_evaluation_gets_its_own():
    console = Console(file=io.StringIO(), force_terminal=True, width=160)
    with TrainingProgress("training run", console) as display:
        display.budget(0.25, "--cpu-minutes 30: 7.5 of 30 CPU-minutes")  # a resumed run: a quarter in
        display.budget(0.30, "--cpu-minutes 30: 9.0 of 30 CPU-minutes")
        budget = display.bar.tasks[0]
        assert budget.completed == 300 and budget.total == 1000
        assert sum(sample.completed for sample in budget._progress) == 50  # the rate counts from where it started
        assert budget.fields["figures"] == "--cpu-minutes 30: 9.0 of 30 CPU-minutes"
        display.evaluating(3)
        display.flown()
        flights = display.bar.tasks[1]
        assert (flights.completed, flights.total) == (1, 3)
        display.evaluated()
        assert len(display.bar.tasks) == 1


def test_piped_it_says_plain_lines_and_no_bar():
    out = io.StringIO()
    console = Console(file=out, force_terminal=False, width=160)
    with TrainingProgress("training run", console) as display:
        display.budget(0.0, "start")
        display.evaluating(2)
        display.flown()
        display.evaluated()
        display.budget(0.5, "--env-steps 1000: 500 of 1,000 env steps")
    assert out.getvalue() == "training: 50% of the budget (--env-steps 1000: 500 of 1,000 env steps)\n"


def test_interrupted_says_one_line_on_stderr_and_gives_130(capsys):
    try:
        assert interrupted("the suite stopped") == INTERRUPTED_EXIT == 130
    finally:
        gc.unfreeze()  # it readies the process's exit: this one goes on
    captured = capsys.readouterr()
    assert captured.err == "interrupted: the suite stopped\n" and captured.out == ""
