"""Saved modules: a trained SAC policy (``model.zip``) plus its contract (``module.json``).

The contract (``companion.contract``) records what the policy was trained against --
observation layout and action mapping versions, aircraft, missions, reward variant -- and
how (command, seed, steps, episodes, wall time, machine, code version).
"""
from __future__ import annotations

from pathlib import Path

from modpilot.companion.contract import (  # noqa: F401  (re-exported: training's view of the contract)
    CONTRACT_FILE,
    MODEL_FILE,
    Contract,
    ModuleError,
    check_contract,
    read_contract,
    write_contract,
)


def load_model(folder: str | Path, env=None, **expect):
    """The SB3 SAC model of module ``folder``, after checking its contract."""
    from .algorithms import algorithm_class

    folder = Path(folder)
    contract = read_contract(folder)
    check_contract(contract, where=str(folder), **expect)
    try:
        model = algorithm_class(contract.algo).load(folder / MODEL_FILE, env=env, device="cpu")
    except Exception as exc:  # zip/pickle errors of many kinds
        raise ModuleError(f"corrupt module model {folder / MODEL_FILE}: {exc}") from exc
    return model, contract
