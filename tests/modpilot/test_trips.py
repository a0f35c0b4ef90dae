"""Issue 17's trips in the `modpilot` commands: what a new user runs into, each pinned down."""
import argparse
import json
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from modpilot.mavlink_defs import modpilot as mavlink2
from modpilot.mavlink_defs.framing import pack
from modpilot.cli import _parser, main, make_console
from modpilot.records import read_flight, save_flight
from modpilot.training.experiments import load_plan

ROOT = Path(__file__).resolve().parents[2]
START_UNIX_S = 1_700_000_000.25  # 2023-11-14T22:13:20.25Z: the tlog's first stamp


def run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "modpilot", *args], capture_output=True, text=True, timeout=timeout)


def _tlog(path: Path, samples: int = 5) -> Path:
    """A small tlog as the SITL writes one: own-ship and target positions, our module status, a text."""
    own, tgt, companion = (mavlink2.MAVLink(None, srcSystem=s, srcComponent=c) for s, c in ((1, 1), (2, 1), (1, 191)))
    records = []
    for i in range(samples):
        t_ms = 1000 * i
        records.append((i, pack(tgt.global_position_int_encode(t_ms, 10_500_000, 20_000_000, 7_000_000, 0,
                                                               25_000, 0, 0, 0), tgt)))
        records.append((i, pack(own.global_position_int_encode(t_ms, 10_000_000 + 1000 * i, 20_000_000, 7_000_000,
                                                               0, 15_000, 0, 0, 0), own)))
        records.append((i, pack(companion.modpilot_module_status_encode(
            t_ms * 1000, 5000.0, 0.1, 0.2, 1 if i >= 3 else 0, i, 1 if i >= 3 else 0, 1, 0,
            b"module2" if i >= 3 else b"module1"), companion)))
    records.append((samples - 1, pack(own.statustext_encode(6, b"handover to module2"), own)))
    path.write_bytes(b"".join(struct.pack(">Q", int(START_UNIX_S * 1e6) + int(t * 1e6)) + p for t, p in records))
    return path


def _flight_json(folder: Path) -> Path:
    samples = [{"t_s": float(i), "phase": 0, "own_lat_deg": 1.0 + i * 1e-3, "own_lon_deg": 2.0, "own_alt_m": 7000.0,
                "tgt_lat_deg": 1.05, "tgt_lon_deg": 2.0, "tgt_alt_m": 7000.0} for i in range(4)]
    return save_flight(folder / "flight.json", samples, names=["m1"])


# -- 8: a tlog with our dialect ------------------------------------------------------------------------------------

@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_the_readme_command_decodes_our_status_message_that_plain_mavlogdump_cannot(tmp_path):
    tlog = _tlog(tmp_path / "flight.tlog")
    mavlogdump = Path(sys.executable).parent / "mavlogdump.py"
    if mavlogdump.exists():  # pymavlink's own tool knows only its dialects: the reason for `modpilot tlog`
        plain = subprocess.run([sys.executable, str(mavlogdump), str(tlog)], capture_output=True, text=True,
                               timeout=60)
        assert "UNKNOWN_45100" in plain.stdout and "MODPILOT_MODULE_STATUS" not in plain.stdout
    documented = re.search(r"\.venv/bin/modpilot (tlog \S+ .*)", (ROOT / "README.md").read_text()).group(1).split()
    assert documented[:2] == ["tlog", "~/modpilot-runs/flights/flight.tlog"]
    r = run("tlog", str(tlog), *documented[2:])
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 6 and sum("MODPILOT_MODULE_STATUS {" in line for line in lines) == 5
    assert "module_name : module2" in lines[-2] and "handover to module2" in lines[-1]
    r = run("tlog", str(tlog), "--types", "MODPILOT_MODULE_STATUS", "--json")
    status = [json.loads(line) for line in r.stdout.splitlines()]
    assert [s["active_module"] for s in status] == [0, 0, 0, 1, 1] and status[-1]["module_name"] == "module2"
    assert status[0]["timestamp"] == pytest.approx(START_UNIX_S) and status[0]["compid"] == 191


def test_tlog_into_a_pipe_closed_early_stops_quietly(tmp_path):
    tlog = _tlog(tmp_path / "flight.tlog", samples=3000)  # more than a pipe's buffer holds
    reader = subprocess.Popen([sys.executable, "-m", "modpilot", "tlog", str(tlog)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE)
    assert reader.stdout.readline()  # `| head -1`
    reader.stdout.close()
    _, err = reader.communicate(timeout=60)
    assert reader.returncode == 141 and b"Broken pipe" not in err and b"Traceback" not in err, err


# -- 3: plot and export-acmi --------------------------------------------------------------------------------------

def test_acmi_reference_time_is_the_flights_start_from_the_tlog(tmp_path):
    tlog = _tlog(tmp_path / "flight.tlog")
    assert read_flight(tlog).start_unix_s == pytest.approx(START_UNIX_S)
    assert main(["export-acmi", str(tlog)]) == 0
    lines = (tmp_path / "flight.acmi").read_text().splitlines()
    assert "0,ReferenceTime=2023-11-14T22:13:20Z" in lines
    assert lines[lines.index("#0.25") + 1].startswith("101,T=")  # the first sample, 0.25 s after ReferenceTime


def test_an_eval_flight_without_a_clock_gets_no_invented_reference_time(tmp_path):
    assert main(["export-acmi", str(_flight_json(tmp_path))]) == 0
    text = (tmp_path / "flight.acmi").read_text()
    assert "ReferenceTime" not in text and "0,RecordingTime=" in text


@pytest.mark.parametrize("command, suffix", [("plot", ".png"), ("export-acmi", ".acmi")])
def test_plot_and_export_refuse_to_overwrite_without_force(tmp_path, capsys, command, suffix):
    flight = _flight_json(tmp_path)
    out = tmp_path / f"flight{suffix}"
    out.write_text("the demo's own file")
    assert main([command, str(flight)]) == 2
    assert "exists: not overwritten (pass --force" in capsys.readouterr().err
    assert out.read_text() == "the demo's own file"
    assert main([command, str(flight), "--out", str(flight), "--force"]) == 2  # never over the flight itself
    assert "is the flight file itself" in capsys.readouterr().err
    assert main([command, str(flight), "--force"]) == 0 and out.stat().st_size > 100
    assert "--force" in _subparser(command).format_help()


# -- 4: messages ----------------------------------------------------------------------------------------------------

def test_a_directory_given_to_plot_is_called_a_directory_and_its_flights_named(tmp_path, capsys):
    _tlog(tmp_path / "flight.tlog")
    assert main(["plot", str(tmp_path)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert f"{tmp_path} is a directory: expected a flight file" in err and "flight.tlog" in err
    assert "no such file" not in err


def test_square_brackets_in_an_error_are_printed(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "[[modules]].tlog")]) == 2
    assert "[[modules]].tlog" in capsys.readouterr().err


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_redirected_output_is_not_wrapped_at_80_columns(tmp_path):
    assert make_console().width > 200  # pytest captures stdout: not a terminal
    # 1-1 at profile modules tabulates the shipped module1's training record: seconds, from a fresh clone
    r = run("experiment", "1-1", "--profile", "modules", "--seed", "1", "--out", str(tmp_path))
    assert r.returncode == 0, r.stdout + r.stderr
    [row] = [line for line in r.stdout.splitlines() if line.startswith("| 1-1 |")]
    assert row.endswith("| 684 |") and "shipped module modules/paper/module1" in row  # one Markdown row, unbroken


def test_an_empty_actor_file_says_so(tmp_path):
    module = tmp_path / "module2"
    shutil.copytree(ROOT / "modules" / "paper" / "module2", module)
    (module / "actor.pt").write_bytes(b"")
    r = run("eval", str(module), "--episodes", "1")
    assert r.returncode == 2 and "empty file (0 bytes)" in r.stderr


# -- 6: help --------------------------------------------------------------------------------------------------------

def _subparser(name: str) -> argparse.ArgumentParser:
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


EVERY_COMMAND = tuple(next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)).choices)


@pytest.mark.parametrize("command", EVERY_COMMAND)
def test_every_option_has_a_help_text_that_shows_its_default(command):
    for action in _subparser(command)._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        assert action.help, f"{command} {action.option_strings or action.dest}: no help text"
        shown = action.default not in (None, False, "", argparse.SUPPRESS) and action.option_strings
        assert not shown or "default" in action.help, f"{command} {action.option_strings}: default not shown"


def test_profile_help_lists_every_profile_of_the_plan():
    text = " ".join(_subparser("experiment").format_help().split())
    for name in load_plan()["profiles"]:
        assert f"{name} (" in text


# -- 7: training-curve ----------------------------------------------------------------------------------------------

def test_training_curve_of_a_run_without_a_finished_episode_says_so(tmp_path):
    from modpilot.training.train import EPISODE_FIELDS

    (tmp_path / "episodes.csv").write_text(",".join(EPISODE_FIELDS) + "\n")
    r = run("training-curve", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "no episode finished yet; nothing to tabulate or plot" in r.stdout
    assert "|" not in r.stdout and not (tmp_path / "training_curve.png").exists() and "legend" not in r.stderr


def test_latencies_print_as_people_read_them():
    from modpilot.commands.vehicle import ms

    assert ms(1.2345678912345678) == "1.23 ms" and ms(None) == "n/a"
