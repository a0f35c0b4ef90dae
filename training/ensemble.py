"""``modpilot ensemble``: learned modules joined into one, their actions averaged.

Members are learned modules (``companion.learned``) of one aircraft, mission, flight mode and
feature set -- e.g. a DAgger run's iterates (``RUN/iterates/evalN``) or the best iterates of
runs of other seeds. The ensemble is itself a learned module: ``module.json`` (the members'
contract, ``hyperparameters.ensemble_of`` listing each member with its training command and
CPU-minutes, their sum the ensemble's cost), ``network.pt`` (format 2: every member's network)
and ``MODEL_CARD.md``. At run time every member sees the same features and the mean of their
actions is flown; the teacher of their training is not on board.
"""
from __future__ import annotations

import json
import shlex
from dataclasses import replace
from pathlib import Path

from modpilot.companion.contract import (ModuleError, code_version, read_contract, resolve_module,
                                         write_contract)
from modpilot.companion.learned import NETWORK_FILE, Ensemble, Network, load_learned, load_network

AGREE = ("aircraft", "missions", "flight_mode", "features", "action_repeat", "observation_version",
         "action_mapping_version")


def _member(folder: Path) -> tuple[dict, Network]:
    contract = read_contract(folder)
    if contract.kind != "learned":
        raise ModuleError(f"{folder}: a {contract.kind!r} module; an ensemble joins learned modules (a network "
                          "over features)")
    network = load_network(folder / NETWORK_FILE)
    if not isinstance(network, Network):
        raise ModuleError(f"{folder}: already an ensemble; give its members instead")
    return contract, network


def make_ensemble(members: list[str | Path], out: str | Path, title: str = "") -> Path:
    """Write the ensemble of ``members`` (module folders) to ``out``; the members are checked to agree."""
    from .ship import _portable

    if len(members) < 2:
        raise ModuleError(f"an ensemble of {len(members)} module(s): give at least 2")
    folders = [resolve_module(m) for m in members]
    resolved = [f.resolve() for f in folders]
    twice = [str(m) for m, r in zip(members, resolved) if resolved.count(r) > 1]
    if twice:
        raise ModuleError(f"one module given {len(twice)} times ({', '.join(twice)}): each member must be "
                          "another network")
    loaded = [_member(f) for f in folders]
    first = loaded[0][0]
    for folder, (contract, _) in zip(folders[1:], loaded[1:]):
        differ = [k for k in AGREE if getattr(contract, k) != getattr(first, k)]
        if differ:
            raise ModuleError(f"{folder} does not fit {folders[0]}: "
                              + ", ".join(f"{k} {getattr(contract, k)!r} against {getattr(first, k)!r}"
                                          for k in differ))
    out = Path(out)
    if out.resolve() in {f.resolve() for f in folders}:
        raise ModuleError(f"{out} is one of the members: write the ensemble to another folder")
    out.mkdir(parents=True, exist_ok=True)
    cpu = [c.hyperparameters.get("process_cpu_minutes") for c, _ in loaded]
    listed = []
    for folder, (contract, _) in zip(folders, loaded):
        selection = folder / "evaluation.json"
        if not selection.is_file():
            selection = folder / "selection.json"
        chosen = json.loads(selection.read_text()) if selection.is_file() else {}
        listed.append({"module": _portable(str(folder)),
                       "command": _portable(contract.command),
                       "process_cpu_minutes": contract.hyperparameters.get("process_cpu_minutes"),
                       "selection_success": chosen.get("success"),
                       "selection_episodes": chosen.get("episodes")})
    shared = {k: v for k, v in first.hyperparameters.items()  # what every member was trained with
              if all(c.hyperparameters.get(k) == v for c, _ in loaded[1:]) and k != "process_cpu_minutes"}
    hyperparameters = {**shared, "ensemble_of": listed,
                       "process_cpu_minutes": round(sum(c for c in cpu if c is not None), 2)}
    contract = replace(first, command=_portable(shlex.join(["modpilot", "ensemble", str(out), *map(str, members)])),
                       env_steps=sum(c.env_steps for c, _ in loaded), episodes=sum(c.episodes for c, _ in loaded),
                       wall_time_s=sum(c.wall_time_s for c, _ in loaded), hyperparameters=hyperparameters,
                       code_version=code_version())
    Ensemble([n for _, n in loaded]).save(out / NETWORK_FILE)
    write_contract(out, contract)
    load_learned(out)  # it loads and flies as a learned module
    (out / "MODEL_CARD.md").write_text(ensemble_card(out.name, title, contract))
    return out


def ensemble_card(name: str, title: str, contract) -> str:
    h = contract.hyperparameters
    rows = ["| member | selected at | CPU-min | training command |", "|---|---|---|---|"]
    for m in h["ensemble_of"]:
        chosen = (f"{m['selection_success']:.0%} of {m['selection_episodes']}" if m.get("selection_success")
                  is not None else "–")
        rows.append(f"| `{m['module']}` | {chosen} | {m['process_cpu_minutes']} | `{m['command']}` |")
    return "\n".join([
        f"# {name}: {title}" if title else f"# {name}",
        "",
        f"**Aircraft** `{contract.aircraft}` · **mission** {' + '.join(contract.missions)} · kind `learned`, "
        f"an ensemble of {len(h['ensemble_of'])} networks · flight mode `{contract.flight_mode}` · features "
        f"`{contract.features}`",
        "",
        "## What flies at run time",
        "",
        f"- **the networks decide every action**: each of {len(h['ensemble_of'])} MLPs (`network.pt`, format 2) "
        f"maps the same `{contract.features}` features (state estimation only: `companion.features`) to an action "
        "in the box; the mean of their actions is flown. No guidance law is on board.",
        f"- flight mode `{contract.flight_mode}`",
        "",
        "## The members",
        "",
        *rows,
        "",
        f"Training cost: {h['process_cpu_minutes']} CPU-minutes, the members' together. Made with "
        f"`{contract.command}`; code {contract.code_version}.",
        "",
    ])


__all__ = ["make_ensemble"]
