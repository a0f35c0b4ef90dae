"""Issue 17's trips in `modpilot train`: transfer from a shipped module, refusals that say why
and leave no run folder behind."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from modpilot.training.modules import ModuleError, read_contract
from modpilot.training.train import TrainConfig, train

SHIPPED = Path(__file__).resolve().parents[2] / "modules" / "paper" / "module2"  # actor.pt, no model.zip


def _state(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=True)["state_dict"]


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_train_from_a_shipped_module_starts_from_its_actor(tmp_path):
    assert not (SHIPPED / "model.zip").exists()  # what made "corrupt module model .../model.zip.zip"
    run = tmp_path / "run"
    # 300 env steps stay below SAC's learning_starts (2000): no update, the actor is still the transferred one
    r = subprocess.run([sys.executable, "-m", "modpilot", "train", "--init-from", str(SHIPPED), "--mission", "track",
                        "--env-steps", "300", "--buffer-size", "1000", "--run-dir", str(run), "--no-progress"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "critics fresh" in r.stderr
    shipped, trained = _state(SHIPPED / "actor.pt"), _state(run / "module" / "actor.pt")
    assert sorted(trained) == sorted(shipped)
    for name, tensor in shipped.items():
        assert torch.equal(trained[name], tensor), name
    assert read_contract(run / "module").init_from == str(SHIPPED)


def _shipped_copy(tmp_path: Path) -> Path:
    copy = tmp_path / "module2"
    shutil.copytree(SHIPPED, copy)
    return copy


@pytest.mark.parametrize("case, expected", [
    ("net_arch", r"its actor is \[256, 256\] \(actor.pt\), this run's --net-arch \[32, 32\].*pass --net-arch 256 256"),
    ("guidance", r"a guidance module .* no network weights to transfer; learn from it with --imitate"),
    ("crossq", r"a crossq actor has layers it lacks"),
    ("empty", r"empty file \(0 bytes\)"),
    ("no_module", r"is not a module: no module.json"),
])
def test_a_source_that_cannot_be_transferred_is_refused_before_anything_is_written(tmp_path, case, expected):
    source = {"guidance": "modules/baseline/pursuit-track", "no_module": str(tmp_path)}.get(case, str(SHIPPED))
    if case == "empty":
        source = _shipped_copy(tmp_path)
        (source / "actor.pt").write_bytes(b"")
    cfg = TrainConfig(run_dir=str(tmp_path / "run"), missions=["track"], env_steps=300, init_from=str(source),
                      net_arch=[32, 32] if case == "net_arch" else [256, 256],
                      algo="crossq" if case == "crossq" else "sac")
    with pytest.raises(ModuleError, match=expected):
        train(cfg, progress_bar=False)
    assert not (tmp_path / "run").exists()


def test_a_run_that_fails_while_setting_up_removes_its_folder(tmp_path):
    cfg = TrainConfig(run_dir=str(tmp_path / "run"), missions=["track"], env_steps=300, net_arch=[32, 32],
                      residual_over=str(tmp_path / "no-such-module"))  # found missing after config.json is written
    with pytest.raises(ModuleError, match="not a module"):
        train(cfg, progress_bar=False)
    assert not (tmp_path / "run").exists()
