"""Flight records without a vehicle: files from evaluation, bad input, ACMI text rules."""
import json

import pytest

from modpilot.acmi import write_acmi
from modpilot.cli import main
from modpilot.records import Flight, FlightFileError, read_flight, save_flight


def _samples(n=5):
    return [{"t_s": 10.0 + i, "phase": 0 if i < 3 else 1, "own_lat_deg": 1.0 + i * 1e-3, "own_lon_deg": 2.0,
             "own_alt_m": 7000.0, "own_roll_deg": 0.0, "own_pitch_deg": 1.0, "own_heading_deg": 0.0,
             "tgt_lat_deg": 1.05, "tgt_lon_deg": 2.0, "tgt_alt_m": 7000.0, "D_m": 5000.0 - i} for i in range(n)]


def test_a_saved_flight_reads_back(tmp_path):
    path = save_flight(tmp_path / "f.json", _samples(), names=["m1", "m2"], label="a, b",
                       events=[{"t_s": 13.0, "text": "handover"}])
    flight = read_flight(path)
    assert flight.names == ["m1", "m2"] and flight.samples == _samples() and flight.label == "a, b"


def test_acmi_escapes_commas_and_marks_the_handover(tmp_path):
    flight = Flight(samples=_samples(), names=["m1", "m2"], label="a, b", events=[{"t_s": 13.0, "text": "x, y"}])
    text = write_acmi(flight, tmp_path / "f.acmi", reference_unix_s=0).read_text()
    assert "0,Title=a\\, b" in text and "0,Event=Message|101|x\\, y" in text
    assert text.index("m2 flying") > text.index("#3.00")  # the phase changes at the 4th sample


@pytest.mark.parametrize("content, expected", [
    (b"hello", "not a tlog and not JSON"),
    (json.dumps({"rows": []}).encode(), "without a 'samples' list"),
    (b"\x00" * 8 + b"\xfd\x09\x00" + b"\x00" * 4, "a tlog without own-ship"),
])
def test_bad_flight_files_say_what_was_expected(tmp_path, content, expected):
    path = tmp_path / "bad"
    path.write_bytes(content)
    with pytest.raises(FlightFileError, match=expected):
        read_flight(path)


def test_cli_plot_of_a_missing_file_is_a_clear_error(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope.tlog")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_cli_plot_and_export_write_their_files(tmp_path):
    path = save_flight(tmp_path / "f.json", _samples(), names=["m1", "m2"])
    assert main(["plot", str(path)]) == 0 and (tmp_path / "f.png").stat().st_size > 10_000
    assert main(["export-acmi", str(path), "--out", str(tmp_path / "x.acmi")]) == 0
    assert (tmp_path / "x.acmi").read_text().count("\n#") == 5


def test_monitor_rejects_a_bad_listen_address(capsys):
    assert main(["monitor", "--listen", "14551", "--once"]) == 2
    assert "expected HOST:PORT" in capsys.readouterr().err


def test_eval_saves_flights_that_plot_and_export(tmp_path):
    from tests.tiny import tiny_module

    module = tiny_module(tmp_path / "m", "track", env_steps=300)
    out = tmp_path / "flights"
    assert main(["eval", str(module), "--episodes", "1", "--seed", "7", "--save-trajectories", str(out)]) == 0
    flight = read_flight(out / "episode-7.json")
    assert len(flight.samples) > 10 and flight.names == ["m"]
    assert {"own_heading_deg", "tgt_heading_deg", "aileron", "throttle", "D_m"} <= set(flight.samples[1])
    assert main(["export-acmi", str(out / "episode-7.json")]) == 0
    assert (out / "episode-7.acmi").read_text().count("\n#") == len(flight.samples)
