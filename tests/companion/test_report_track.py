"""companion.estimation.ReportTrack: the target's motion from its distinct reports over a sparse, noisy
link -- the heading from HCA (its sign), the speed along the path, held reports counted once, a
handover's moved reference point carried."""
import math
import shutil

import numpy as np
import pytest

from modpilot.companion.contract import ModuleError
from modpilot.companion.estimation import ReportTrack, TargetTrack
from modpilot.companion.guidance import load_guidance
from modpilot.companion.observation import HISTORY, INDEX, SCALES, STATE_SIZE, ObservationStack
from tests.companion.test_guidance import TRACK

STEP_S = 0.2


def target_at(t_s: float, speed_mps: float, heading0_rad: float, rate_rps: float) -> tuple[np.ndarray, float]:
    """(north, east) and heading of a target flying a constant-rate turn (a straight line at rate 0)."""
    heading = heading0_rad + rate_rps * t_s
    if rate_rps == 0.0:
        return speed_mps * t_s * np.array([math.cos(heading0_rad), math.sin(heading0_rad)]), heading
    radius = speed_mps / rate_rps
    return radius * np.array([math.sin(heading) - math.sin(heading0_rad),
                              math.cos(heading0_rad) - math.cos(heading)]), heading


def fly(tracks, seconds: float, *, speed=120.0, heading0=0.4, rate=0.0, own_psi=0.5, report_hz=1.2,
        noise_m=90.0, seed=0, shift_at_s=None):
    """Feed every track the same link: the target's report (noisy) every 1 / report_hz s, held in
    between, seen from a UAV 1.5 km behind it flying ``own_psi``; returns each track's motion() per decision
    and the true (velocity, rate) then."""
    rng = np.random.default_rng(seed)
    stack = ObservationStack()
    every = round(1.0 / (report_hz * STEP_S))
    out, truth = [[] for _ in tracks], []
    report, moved = None, np.zeros(2)
    for k in range(round(seconds / STEP_S)):
        t = k * STEP_S
        pos, heading = target_at(t, speed, heading0, rate)
        if k % every == 0:
            report = (pos + rng.normal(0.0, noise_m, 2), heading)
        own = report[0] - 1500.0 * np.array([math.cos(heading0), math.sin(heading0)])  # (noise-free own)
        raw = np.zeros(STATE_SIZE)
        raw[INDEX["x"]], raw[INDEX["y"]] = own - moved
        raw[INDEX["z"]], raw[INDEX["u"]] = 7620.0, 150.0
        raw[INDEX["dx"]], raw[INDEX["dy"]] = report[0] - own
        raw[INDEX["psi"]] = own_psi
        raw[INDEX["HCA"]] = abs(math.remainder(own_psi - report[1], 2.0 * math.pi))
        obs = stack.reset(raw / SCALES) if k == 0 else stack.push(raw / SCALES)
        if shift_at_s is not None and k == round(shift_at_s / STEP_S):  # a handover re-expresses x, y
            moved = np.array([12_000.0, -3_000.0])
            obs = stack.move_reference(*moved)
        frames = obs.astype(np.float64).reshape(HISTORY, STATE_SIZE) * SCALES
        for track, rows in zip(tracks, out):
            track.update(frames)
            rows.append(track.motion())
        truth.append((speed * np.array([math.cos(heading), math.sin(heading)]), rate))
    return out, truth


def velocity_errors(rows, truth, after_s=25.0):
    start = round(after_s / STEP_S)
    return np.array([np.hypot(*(r[0] - v)) for r, (v, _) in zip(rows[start:], truth[start:])])


def test_over_noisy_held_reports_the_velocity_is_several_times_closer_than_the_fit_of_every_decision():
    """ADS-B at 1.2 Hz with 90 m of noise (3x its grade): the quadratic of every decision's position
    (TargetTrack, 12 s) fits a staircase; the reports alone, their heading from HCA, do far better."""
    fit, reports = TargetTrack(12.0, STEP_S), ReportTrack(20.0, 4.0, STEP_S)
    (rows_fit, rows_reports), truth = fly([fit, reports], 120.0)
    err_fit, err_reports = velocity_errors(rows_fit, truth), velocity_errors(rows_reports, truth)
    assert np.median(err_reports) < 3.0  # m/s, of a 120 m/s target
    assert np.median(err_reports) < 0.25 * np.median(err_fit)
    assert np.percentile(err_reports, 95) < 8.0


@pytest.mark.parametrize("rate_deg_s", [3.0, -3.0])
def test_a_turning_target_s_heading_sign_and_rate_are_found_either_side_of_the_own_heading(rate_deg_s):
    # the target turns through the own heading (0.5 rad): HCA alone cannot say which side it is on
    rate = math.radians(rate_deg_s)
    (rows,), truth = fly([ReportTrack(20.0, 4.0, STEP_S)], 60.0, rate=rate, heading0=0.5 - rate * 20.0, noise_m=30.0)
    start = round(25.0 / STEP_S)
    rates = np.degrees([r[1] for r in rows[start:]])
    # reports arrive 0.8 s apart and are held: the fitted heading is their newest, up to 0.8 s old
    assert np.median(np.abs(rates - rate_deg_s)) < 0.2
    assert np.median(velocity_errors(rows, truth)) < 6.0 and np.percentile(velocity_errors(rows, truth), 95) < 12.0


def test_a_held_report_counts_once_and_a_handover_shift_keeps_the_reports():
    track = ReportTrack(20.0, 4.0, STEP_S)
    (rows,), truth = fly([track], 40.0, report_hz=1.0, noise_m=0.0, shift_at_s=30.0)
    assert len(track.reports) in (20, 21)  # one per second over the 20 s kept, not one per decision
    vel, rate, climb = rows[-1]
    assert np.allclose(vel, truth[-1][0], atol=0.5) and abs(rate) < 1e-6 and abs(climb) < 1e-6
    assert len(rows) == 200 and all(np.hypot(*r[0]) > 100.0 for r in rows[150:])  # the shift did not restart it


def test_a_new_flight_starts_the_reports_again():
    track = ReportTrack(20.0, 4.0, STEP_S)
    fly([track], 30.0, noise_m=0.0)
    fly([track], 0.6, noise_m=0.0, heading0=2.0)  # a new stack: no continuation of the last one
    assert len(track.reports) == 1 and track.motion()[0].tolist() == [0.0, 0.0]


def test_the_stabilised_modules_fly_on_the_reports_and_bad_windows_are_refused(tmp_path):
    for mode in ("approach", "track"):
        pilot = load_guidance(TRACK.parent / f"pursuit-{mode}-stabilised")
        assert pilot.gains.target_speed_window_s > 0.0 and isinstance(pilot._track, ReportTrack)
    assert isinstance(load_guidance(TRACK)._track, TargetTrack)  # the manual module keeps the fit
    for line, message in (("target_speed_window_s = -1.0", "target_speed_window_s = -1.0: expected a window >= 0"),
                          ("target_rate_window_s = 0.0", "target_rate_window_s = 0.0: expected a window > 0")):
        folder = tmp_path / line.split()[0]
        shutil.copytree(TRACK, folder)
        text = (folder / "guidance.toml").read_text()
        key = line.split()[0]
        written = next(old for old in text.splitlines() if old.startswith(key + " "))
        (folder / "guidance.toml").write_text(text.replace(written, line))
        with pytest.raises(ModuleError, match=message):
            load_guidance(folder)
