"""The built wheel is complete: installed outside the checkout, it flies the shipped modules.

The wheel is built from the checkout as pip builds it (an isolated build with the
setuptools pyproject.toml asks for), installed
with no dependencies into a fresh venv in a temporary folder whose dependencies come from
this venv's site-packages (a .pth path: torch and the rest are not installed twice), and
run from a folder that is not the checkout. Slow: a demo flight.
"""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow
EXPECTED_TOP = {"modpilot"}  # the only import name the wheel may install


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"  # a copy: setuptools writes build/ and *.egg-info beside the sources
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".venv", ".git", "build", "dist", "*.egg-info",
                                                                "__pycache__", ".pytest_cache"))
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "-w", str(tmp / "dist"),
                            "-q"], capture_output=True, text=True, timeout=600, cwd=tmp)
    assert build.returncode == 0, build.stdout + build.stderr
    warnings = [ln for ln in (build.stdout + build.stderr).splitlines() if "Warning" in ln or "deprecated" in ln]
    wheel = next((tmp / "dist").glob("modpilot-*.whl"))
    venv.create(tmp / "venv", with_pip=True)
    site = next((tmp / "venv" / "lib").glob("python3*/site-packages"))
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    pip = subprocess.run([str(tmp / "venv" / "bin" / "pip"), "install", "--no-deps", "--no-index", "-q", str(wheel)],
                         capture_output=True, text=True, timeout=600)
    assert pip.returncode == 0, pip.stdout + pip.stderr
    return tmp, site, warnings


def _run(tmp: Path, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{tmp / 'venv' / 'bin'}:{env.get('PATH', '')}"
    work = tmp / "elsewhere"
    work.mkdir(exist_ok=True)
    return subprocess.run([str(tmp / "venv" / "bin" / "modpilot"), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=work, env=env)


def test_the_wheel_installs_one_name_and_builds_without_warnings(installed):
    tmp, site, warnings = installed
    assert not warnings, warnings
    ours = {p.name for p in site.iterdir()} - {"pip", "setuptools", "_distutils_hack", "pkg_resources",
                                               "deps.pth", "distutils-precedence.pth", "__pycache__"}
    names = {n for n in ours if not n.endswith(".dist-info")}
    assert names == EXPECTED_TOP, names
    where = subprocess.run([str(tmp / "venv" / "bin" / "python"), "-c",
                            "import modpilot.sitl, modpilot.modules as m; print(modpilot.sitl.__file__); "
                            "print(m.MODULES_DIR)"], capture_output=True, text=True, cwd=tmp, timeout=120)
    sitl_file, modules_dir = where.stdout.split()
    assert Path(sitl_file).is_relative_to(site) and Path(modules_dir).is_relative_to(site), where.stdout
    for data in ("modules/type1.toml", "modules/baseline/pursuit-track/module.json", "companion/missions/track-hold.toml",
                 "training/experiments.toml", "training/suites/generalist.toml", "sitl/scenarios/track-any.toml",
                 "aircraft/uav_type2/uav_type2.xml", "mavlink_defs/modpilot.xml"):
        assert (site / "modpilot" / data).is_file(), data


def test_the_installed_package_evaluates_a_shipped_module_by_name(installed):
    tmp, _, _ = installed
    run = _run(tmp, "eval", "baseline/pursuit-track", "--episodes", "1", "--json")
    assert run.returncode == 0, run.stdout + run.stderr
    assert json.loads(run.stdout)["success_rate"] == 1.0
    missing = _run(tmp, "eval", "no-such-module", "--episodes", "1")
    assert missing.returncode != 0 and "baseline/pursuit-track" in missing.stdout + missing.stderr  # names what ships


def test_the_installed_package_flies_the_demo(installed):
    tmp, _, _ = installed
    run = _run(tmp, "demo", "--out", str(tmp / "demo"), timeout=900)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "mission SUCCESS" in run.stdout
    assert (tmp / "demo" / "flight.tlog").is_file()
