"""`modpilot demo` refuses a bad scenario, graph or mission before it starts a process or makes its run
folder, with the reason the SITL or the companion would give (the real command, in a subprocess)."""
import subprocess
import sys
import time
from pathlib import Path

import pytest

from modpilot.sitl.scenario import scenario_path
from tests.mavtools import fresh_instance

BASELINE = Path(__file__).resolve().parents[2] / "modules" / "baseline"


def run(*args: str) -> tuple[subprocess.CompletedProcess, float]:
    started = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "modpilot", *args], capture_output=True, text=True, timeout=120)
    return out, time.monotonic() - started


def _bad_inputs(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    """name -> (demo arguments, the error line expected)"""
    malformed = tmp_path / "malformed.toml"
    malformed.write_text('name = "broken"\n[own_ship\nlat_deg = 4.5\n')
    misspelt = tmp_path / "misspelt.toml"
    misspelt.write_text(scenario_path("track").read_text().replace("speed_fps =", "sped_fps ="))
    missing_module = tmp_path / "missing-module.toml"
    missing_module.write_text('[[modules]]\nname = "a"\npath = "no-such-module"\nmission = "approach-hold"\n')
    bad_mission = tmp_path / "bad-mission.toml"
    bad_mission.write_text(f'[[modules]]\nname = "a"\npath = "{BASELINE / "pursuit-approach"}"\n'
                           'mission = "aproach-hold"\n')
    return {
        "unknown scenario": (["--scenario", "aproach+track"], "unknown scenario 'aproach+track'. Did you mean "
                             "'approach+track' or 'approach+track-any'?"),
        "malformed scenario": (["--scenario", str(malformed)], f"cannot read scenario file {malformed}: "),
        "misspelt scenario key": (["--scenario", str(misspelt)], "missing field target.speed_fps; unknown field "
                                  "target.sped_fps (did you mean target.speed_fps, which is missing?)"),
        "no graph file": (["--graph", str(tmp_path / "nope.toml")], "no module graph"),
        "missing module": (["--graph", str(missing_module)], "no-such-module"),
        "misspelt mission": (["--graph", str(bad_mission)], "unknown mission 'aproach-hold'"),
    }


@pytest.mark.parametrize("case", ["unknown scenario", "malformed scenario", "misspelt scenario key", "no graph file",
                                  "missing module", "misspelt mission"])
def test_a_bad_input_fails_the_demo_at_once_and_leaves_no_run_folder(case, tmp_path):
    args, expected = _bad_inputs(tmp_path)[case]
    out_dir = tmp_path / "run"
    out, elapsed_s = run("demo", "--instance", str(fresh_instance()), "--out", str(out_dir), "--quiet", *args)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), out.stdout + out.stderr
    assert expected in lines[0], lines[0]
    assert "Traceback" not in out.stderr and "companion" not in out.stdout.lower(), out.stdout
    assert not out_dir.exists()  # no folder, no logs: nothing was started
    assert elapsed_s < 30  # no process to wait for (the interpreter and its imports only)


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_the_demo_says_what_modpilot_sitl_says_of_a_misspelt_scenario(tmp_path):
    sitl, _ = run("sitl", "--scenario", "aproach+track", "--instance", str(fresh_instance()))
    demo, _ = run("demo", "--scenario", "aproach+track", "--instance", str(fresh_instance()), "--out",
                  str(tmp_path / "run"))
    assert sitl.returncode == demo.returncode == 2
    assert demo.stderr.strip() == sitl.stderr.strip() and "Did you mean 'approach+track'" in sitl.stderr


def test_a_shipped_graph_by_its_checkout_path_passes_the_check_from_any_folder(tmp_path, monkeypatch):
    """The check reads a graph as the companion does: a shipped one by its checkout path, from anywhere."""
    from modpilot.demo import Demo, DemoConfig

    monkeypatch.chdir(tmp_path)
    demo = Demo(DemoConfig(graph="modules/paper/type1.toml", out=str(tmp_path / "run")))
    assert demo.check() == Path("modules/paper/type1.toml")
    assert Demo(DemoConfig(aircraft="uav_type2", out=str(tmp_path / "run"))).check().name == "type2.toml"
    assert not (tmp_path / "run").exists()
