"""The module kinds: one table, kind -> what flies it (and what ships it), consulted by every caller.

A module folder's ``module.json`` names its kind (``Contract.kind``; "sac" in files older than the
field). ``companion.contract.read_contract`` refuses a kind that is not a row here (with a "did you
mean"); ``companion.policy.load_pilot`` reads the contract once and hands it to the kind's loader,
``loader(folder, aircraft=None, mission=None, contract=None)`` (without a contract a loader reads it
itself, so each can be called on its own). ``modpilot ship-module`` (``training.ship``) copies a
kind's files with its shipper, ``shipper(run, module, out, contract, title)``; a kind without one
(a guidance law, written by hand) is not shipped from a run.

Loaders and shippers are named as ``"module:attribute"`` entry points and imported only when used
(Gymnasium's ``entry_point``): opening a guidance law imports no torch, and the companion imports
nothing of ``training`` -- a shipper is resolved on the training side only.

Adding a kind: a row here and the kind's own file (its loader; a shipper if it ships).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class ModuleKind:
    name: str  # module.json "kind"
    summary: str  # what decides in its loop, in words (the unknown-kind error lists them)
    loader: str  # entry point of its pilot: "module:attribute"
    shipper: str | None = None  # entry point of `modpilot ship-module`'s copy of its files (training side)
    any_aircraft: bool = False  # may say aircraft "any" (companion.contract.ANY_AIRCRAFT): reads no airframe input


KINDS: dict[str, ModuleKind] = {kind.name: kind for kind in (
    ModuleKind("sac", "a trained actor", "modpilot.companion.policy:Policy",
               shipper="modpilot.training.ship:ship_actor"),
    ModuleKind("guidance", "a guidance law", "modpilot.companion.guidance:load_guidance", any_aircraft=True),
    ModuleKind("residual", "a trained correction over a base module", "modpilot.companion.residual:load_residual",
               shipper="modpilot.training.ship:ship_residual"),
    ModuleKind("learned", "a network over estimated features", "modpilot.companion.learned:load_learned",
               shipper="modpilot.training.ship:ship_learned"),
)}
MODULE_KINDS = tuple(KINDS)


def entry_point(reference: str):
    """The object a ``"module:attribute"`` reference names (its module imported now)."""
    module, _, attribute = reference.partition(":")
    return getattr(importlib.import_module(module), attribute)


def loader(kind: str):
    """The loader of module kind ``kind`` (a row of KINDS: read_contract has checked it)."""
    return entry_point(KINDS[kind].loader)


__all__ = ["KINDS", "MODULE_KINDS", "ModuleKind", "entry_point", "loader"]
