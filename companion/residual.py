"""A residual module: a trained network's correction added to a base pilot's command.

``action = clip(base(obs) + scale * clip(network(obs), -1, 1))`` per axis (s_x, s_y, tau, rho),
within the action box of ``companion.action``: :func:`combine`, the one formula, which the
training env (``training.residual_env``) flies too, with the one default scale
``DEFAULT_SCALE``. The base is any pilot (the classical guidance law of ``modules/baseline``);
the network is a SAC actor (``actor.pt``) trained by ``modpilot train --residual-over BASE`` on
the residual alone. A network that outputs zero flies exactly the base: learning starts from
the base's competence and can only spend its ``scale`` of authority where the law is weak
(delays, noise, hard turns).

A residual module folder holds ``module.json`` (kind ``residual``), ``actor.pt`` and
``residual.toml``::

    base = "base"                   # the base module's folder, relative to this one
    scale = [0.3, 0.3, 0.2, 0.2]    # authority per axis: s_x, s_y, tau, rho

The base module is copied into the folder (``base/``) when a run writes its module, so a
residual module is self-contained.
"""
from __future__ import annotations

import math
import time
import tomllib
from pathlib import Path

import numpy as np

from .action import ACTION_HIGH, ACTION_LOW
from .actor import ACTOR_FILE, Actor
from .contract import Contract, ModuleError, check_contract, module_name, read_contract
from .policy import load_pilot

RESIDUAL_FILE = "residual.toml"
DEFAULT_SCALE = (0.3, 0.3, 0.2, 0.2)  # stick x, stick y, throttle, rudder


def combine(base, correction, scale) -> np.ndarray:
    """The residual's command: ``base`` plus ``scale`` x ``correction`` clipped to [-1, 1], clipped
    to the action box (float32, per axis s_x, s_y, tau, rho)."""
    correction = np.clip(np.asarray(correction, dtype=np.float32), -1.0, 1.0)
    return np.clip(np.asarray(base, dtype=np.float32) + scale * correction, ACTION_LOW, ACTION_HIGH)


class ResidualPilot:
    """``base`` plus ``scale`` x the correction ``correction(obs)`` returns (each axis in [-1, 1])."""

    def __init__(self, base, correction, scale=DEFAULT_SCALE, name: str = "residual", contract=None):
        self.base, self.correction = base, correction
        self.scale = np.asarray(scale, dtype=np.float32)
        if self.scale.shape != (4,) or np.any(self.scale < 0) or not np.all(np.isfinite(self.scale)):
            raise ModuleError(f"residual scale {scale!r}: expected 4 non-negative numbers (s_x, s_y, tau, rho)")
        self.name, self.contract = name, contract
        self.last_inference_s = math.nan

    def reset(self, trim_throttle: float | None = None, held_throttle: float | None = None) -> None:
        self.base.reset(trim_throttle=trim_throttle, held_throttle=held_throttle)

    def act(self, observation: np.ndarray) -> np.ndarray:
        started = time.perf_counter()
        action = combine(self.base.act(observation), self.correction(observation), self.scale)
        self.last_inference_s = time.perf_counter() - started
        return action


def read_residual(folder: Path) -> tuple[Path, tuple[float, ...]]:
    """(base folder, scale) of a residual module folder."""
    path = Path(folder) / RESIDUAL_FILE
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ModuleError(f"residual module {folder}: cannot read {RESIDUAL_FILE}: {exc}") from exc
    unknown = sorted(set(data) - {"base", "scale"})
    if unknown or "base" not in data:
        raise ModuleError(f"{path}: expected 'base' (a folder) and optionally 'scale', got {sorted(data)}")
    return (Path(folder) / data["base"]).resolve(), tuple(float(v) for v in data.get("scale", DEFAULT_SCALE))


def write_residual(folder: Path, base: str, scale) -> None:
    values = ", ".join(f"{float(v):g}" for v in scale)
    (Path(folder) / RESIDUAL_FILE).write_text(
        f'# companion.residual: action = base + scale x network, per axis (s_x, s_y, tau, rho)\n'
        f'base = "{base}"\nscale = [{values}]\n')


def load_residual(folder: str | Path, aircraft: str | None = None, mission: str | None = None,
                  contract: Contract | None = None) -> ResidualPilot:
    """The pilot of a residual module folder: its base (any module, by ``load_pilot``) and its ``actor.pt``."""
    folder = Path(folder)
    contract = contract or read_contract(folder)
    check_contract(contract, aircraft=aircraft, where=str(folder),
                   missions=None if mission is None else [mission])
    base_folder, scale = read_residual(folder)
    base = load_pilot(base_folder, aircraft=aircraft)
    try:
        actor = Actor(folder / ACTOR_FILE)
    except Exception as exc:
        raise ModuleError(f"corrupt residual weights in {folder / ACTOR_FILE}: {exc}") from exc
    # the actor's box is the residual's [-1, 1]^4
    return ResidualPilot(base, actor.act, scale, name=module_name(folder), contract=contract)
