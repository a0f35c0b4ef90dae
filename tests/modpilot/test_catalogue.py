"""`modpilot modules`: every shipped module and graph, read from their own files."""
import pytest
import json
import subprocess
import sys

from modpilot.catalogue import catalogue
from modpilot.modules import MODULES_DIR


def test_every_shipped_module_and_graph_is_listed_with_its_contract_and_suite():
    data = catalogue()
    names = {m["name"] for m in data["modules"]}
    folders = {str(p.parent.relative_to(MODULES_DIR)) for p in MODULES_DIR.rglob("module.json")
               if "base" not in p.parent.relative_to(MODULES_DIR).parts}
    assert names == folders and "baseline/pursuit-track-stabilised" in names
    learned = {m["name"]: m for m in data["modules"] if m["kind"] == "learned"}
    track = learned["learned/type1-track"]
    assert track["missions"] == ["track-hold"] and track["flight_mode"] == "stabilised" and track["learner"] == "dagger"
    assert track["cpu_minutes"] == json.loads((MODULES_DIR / "learned/type1-track/selection.json").read_text())[
        "process_cpu_minutes"]
    line = (MODULES_DIR / "learned/type1-track/suite.md").read_text().splitlines()[2]
    assert f"{track['suite']['flights']} flights, overall success {100 * track['suite']['success']:.1f}%" in line
    graphs = {g["name"]: g for g in data["graphs"]}
    assert graphs["type1.toml"]["modules"] == ["baseline/pursuit-approach-stabilised",
                                               "baseline/pursuit-track-stabilised"]


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_the_command_prints_tables_json_and_refuses_an_unknown_kind():
    run = [sys.executable, "-m", "modpilot", "modules"]
    table = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert table.returncode == 0 and "learned/type2-track" in table.stdout and "type1.toml" in table.stdout
    only = json.loads(subprocess.run(run + ["--json", "--kind", "guidance"], capture_output=True, text=True,
                                     timeout=120).stdout)
    assert only["modules"] and all(m["kind"] == "guidance" for m in only["modules"])
    bad = subprocess.run(run + ["--kind", "nope"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "the shipped modules' kinds are" in bad.stderr


@pytest.mark.slow  # over 4.5 s: not in the fast subset (-m 'not slow')
def test_a_graph_made_for_one_aircraft_is_flown_on_it_and_refused_on_another(tmp_path):
    from modpilot.companion.modules import check_graph_aircraft, graph_aircraft

    assert graph_aircraft("modules/type2.toml") == "uav_type2"
    assert graph_aircraft("modules/baseline/pursuit-stabilised.toml") is None  # the law flies any aircraft
    assert check_graph_aircraft("modules/type2.toml", None) == "uav_type2"  # the suite's default: the graph's own
    run = [sys.executable, "-m", "modpilot", "suite", "--graph", "modules/type2.toml", "--suite", "paper",
           "--aircraft", "uav_type1", "--episodes", "1"]
    refused = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2
    assert "graph modules/type2.toml is made for uav_type2, not uav_type1" in " ".join(refused.stderr.split())
    out = tmp_path / "t2"
    flown = subprocess.run(run[:-4] + ["--only", "paper track", "--episodes", "1", "--out", str(out)],
                           capture_output=True, text=True, timeout=300)
    assert flown.returncode == 0, flown.stderr
    assert json.loads((out / "suite.json").read_text())["aircraft"] == "uav_type2"


def test_the_modules_readmes_name_every_shipped_module_and_quote_the_learned_ones_suite_from_their_cards():
    readme = (MODULES_DIR / "README.md").read_text()
    for m in catalogue()["modules"]:
        group, name = m["name"].split("/", 1)
        own = MODULES_DIR / group / "README.md"
        text = readme + (own.read_text() if own.is_file() else "")
        assert name in text, f"{m['name']} is shipped but neither modules/README.md nor {group}/README.md names it"
    learned = (MODULES_DIR / "learned" / "README.md").read_text()
    for m in catalogue()["modules"]:
        if m["kind"] != "learned" or m["suite"] is None or m["suite"]["suite"] != "generalist":
            continue
        row = next(line for line in learned.splitlines() if line.startswith(f"| {m['name'].split('/', 1)[1]} |"))
        assert f"**{100 * m['suite']['success']:.1f} %**" in row or f"**{100 * m['suite']['success']:.0f} %**" in row, \
            f"modules/learned/README.md's row of {m['name']} does not quote its card's generalist figure"
