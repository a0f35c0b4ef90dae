"""Issue 23 item 5: a demo flight per UAV over UDP with the SITL degrading the companion's stream
(`modpilot demo --link`, i.e. `modpilot sitl --link`): own-ship telemetry 0.6 s late, the target's
reports 1 s late at 2 Hz, held in between -- the whole approach from 70 km, the handover and the
tracking, as the README's demo flies it, by the default graph (the law in the vehicle's stabilised
mode; in the manual mode it times out over this link: docs/results.md, the robust suite). The ground
station and the tlog stay true."""
import json
import subprocess
import sys

import pytest

from tests.mavtools import fresh_instance

pytestmark = pytest.mark.slow

LATE_SPARSE = '{"own_delay_s": 0.6, "target_delay_s": 1.0, "target_report_hz": 2.0}'


@pytest.mark.parametrize("aircraft", ["uav_type1", "uav_type2"])
def test_the_default_graph_flies_the_demo_over_a_late_sparse_link(tmp_path, aircraft):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "modpilot", "demo", "--instance", str(fresh_instance()), "--quiet",
                           "--aircraft", aircraft, "--link", LATE_SPARSE, "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["result"] == "success" and proc.returncode == 0, proc.stdout + proc.stderr
    assert summary["link"]["own_delay_s"] == 0.6 and summary["link"]["target_report_hz"] == 2.0
    assert [h["from"] for h in summary["handovers"]] == ["pursuit-approach"]
    assert summary["final"]["D_m"] < 2400.0
    companion = (out / "companion.log").read_text()
    assert "stabilised" in companion  # the mode it flew in, set by the companion before each module


@pytest.mark.parametrize("aircraft", ["uav_type1", "uav_type2"])
def test_the_default_graph_flies_the_demo_over_the_degraded_family_judged_on_fitted_reports(tmp_path, aircraft):
    # `--link degraded` draws the link from the family (seed 0: the target's reports 2 s late at 1.2 Hz and
    # 95 m noisy, dropouts): on the latest report the companion's judge never saw Eq. 11's heading held
    # for 30 s and timed out in tracking; on the fit of the last 8 s of reports (companion.judged_target)
    # type 1's flight succeeds, and type 2's since the law estimates the target from its distinct reports
    # (companion.estimation.ReportTrack; before, it timed out in tracking)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "modpilot", "demo", "--instance", str(fresh_instance()), "--quiet",
                           "--aircraft", aircraft, "--link", "degraded", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["result"] == "success" and proc.returncode == 0, proc.stdout + proc.stderr
    assert summary["link"]["noise"]["target_position_noise_m"] > 50.0  # a noisy link, not the gentle one
    assert [h["to"] for h in summary["handovers"]] == ["pursuit-track"] and summary["final"]["D_m"] < 2400.0
