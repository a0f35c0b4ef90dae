"""A worker's configuration error is reported once, in its own words, and never retried."""
from pathlib import Path

import pytest

from modpilot.training.experiments import PLAN_FILE
from modpilot.training.sweep import LocalBackend, RunFailed, RunSpec, attempts


def test_a_configuration_error_in_a_worker_fails_the_run_at_once_with_its_reason(tmp_path):
    missing = tmp_path / "no-such-run"
    plan = tmp_path / "plan.toml"
    plan.write_text(Path(PLAN_FILE).read_text().replace('"1-2" = "~/modpilot-runs/module2"', f'"1-2" = "{missing}"'))
    spec = RunSpec("1-2", 1, "modules", str(tmp_path / "out"), plan_file=str(plan))
    backend = LocalBackend(workers=1, retries=2, log=lambda *_: None)
    backend.submit(spec)
    with pytest.raises(RunFailed, match="no-such-run") as failed:
        for _ in range(600):  # 5 minutes at most; a worker that imports torch needs seconds
            backend.wait(timeout_s=0.5)
    backend.shutdown()
    assert "retry" not in str(failed.value) and "Traceback" not in str(failed.value)
    assert attempts(tmp_path / "out", spec.key) == 1  # started once: not retried
