"""An instance outside 0..99 is refused once, where the ports are computed: a plain error, exit 2."""
import pytest

from modpilot.cli import main


@pytest.mark.parametrize("argv", [
    ["monitor", "--instance", "4000", "--once", "--no-zenoh"],
    ["companion", "--instance", "4000", "--module", "modules/paper/module2", "--no-zenoh", "--connect-timeout", "1"],
    ["demo", "--instance", "-1"],
    ["sitl", "--instance", "100"],
])
def test_out_of_range_instances_exit_2_with_the_rule(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "expected a whole number 0..99" in err and "Traceback" not in err
