"""The table of module kinds: every kind loads by its row, each module.json is read once, an
unknown kind gets a "did you mean"; one table of learners; one residual formula."""
from __future__ import annotations

import json
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from modpilot.companion.contract import CONTRACT_FILE, ModuleError, resolve_module
from modpilot.companion.guidance import GuidancePilot
from modpilot.companion.kinds import KINDS, MODULE_KINDS, entry_point
from modpilot.companion.learned import LearnedPilot
from modpilot.companion.policy import LEARNERS, Policy, learner_class, load_pilot
from modpilot.companion.residual import DEFAULT_SCALE, ResidualPilot, combine, read_residual

SHIPPED = {"sac": ("paper/module2", Policy), "guidance": ("baseline/pursuit-track", GuidancePilot),
           "residual": ("residual/type1-track", ResidualPilot), "learned": ("learned/type1-track", LearnedPilot)}


def test_every_kind_has_a_shipped_module_that_loads_by_its_row():
    assert set(SHIPPED) == set(KINDS) == set(MODULE_KINDS)
    for kind, (name, pilot_type) in SHIPPED.items():
        pilot = load_pilot(name)
        assert pilot.contract.kind == kind and isinstance(pilot, pilot_type), name
        assert callable(entry_point(KINDS[kind].loader))


def test_load_pilot_reads_each_contract_once(monkeypatch):
    reads: Counter[Path] = Counter()
    read_text = Path.read_text

    def counting(self, *args, **kwargs):
        if self.name == CONTRACT_FILE:
            reads[self.resolve()] += 1
        return read_text(self, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", counting)
    for kind, (name, _) in SHIPPED.items():
        reads.clear()
        load_pilot(name)
        assert set(reads.values()) == {1}, f"{name}: {dict(reads)}"
        assert len(reads) == (2 if kind == "residual" else 1)  # a residual: its own contract and its base's


def test_an_unknown_kind_is_refused_with_the_closest_and_every_kind(tmp_path):
    folder = tmp_path / "m"
    shutil.copytree(resolve_module("baseline/pursuit-track"), folder)
    data = json.loads((folder / CONTRACT_FILE).read_text())
    (folder / CONTRACT_FILE).write_text(json.dumps({**data, "kind": "guidence"}))
    with pytest.raises(ModuleError, match=r"kind = 'guidence' is not a module kind\. Did you mean 'guidance'\?") as e:
        load_pilot(folder)
    assert all(f"{kind.name!r}: {kind.summary}" in str(e.value) for kind in KINDS.values())


def test_only_a_kind_that_may_says_any_aircraft():
    assert [k.name for k in KINDS.values() if k.any_aircraft] == ["guidance"]
    load_pilot("baseline/pursuit-track", aircraft="uav_type2")  # the law: any aircraft
    with pytest.raises(ModuleError, match="aircraft: module 'uav_type1', requested 'uav_type2'"):
        load_pilot("paper/module2", aircraft="uav_type2")


def test_a_learner_outside_the_table_is_refused_with_the_table():
    with pytest.raises(ModuleError, match=r"unknown learner 'a2c': expected one of \['sac', 'tqc'"):
        learner_class("a2c")
    assert learner_class("sac").__name__ == "SAC" and learner_class("ppo").__name__ == "PPO"
    assert {name for name, row in LEARNERS.items() if row.plain_actor} == {"sac", "tqc", "ppo"}


def test_the_residual_adds_its_clipped_correction_within_its_scale_and_the_action_box():
    base = np.array([0.9, 0.0, 0.95, -0.9], dtype=np.float32)
    scale = np.asarray(DEFAULT_SCALE, dtype=np.float32)
    out = combine(base, [5.0, -5.0, 0.1, -1.0], scale)
    assert out.dtype == np.float32
    assert np.allclose(out, [1.0, -0.3, 0.97, -1.0])  # correction clipped to +-1, then the box
    assert np.array_equal(combine(base, np.zeros(4), scale), base)


def test_a_residual_file_without_scale_flies_the_one_default(tmp_path):
    (tmp_path / "residual.toml").write_text('base = "base"\n')
    assert read_residual(tmp_path) == ((tmp_path / "base").resolve(), DEFAULT_SCALE)
