"""A module as the companion flies it: contract checked, actions deterministic.

``load_pilot`` opens any module folder by its contract's kind (a trained SAC actor here, a
guidance law in ``companion.guidance``).

Modules are the folders ``modpilot train`` writes (``module.json`` + ``actor.pt``, the actor
alone, + ``model.zip``, the whole SB3 model for transfer learning) or ``modpilot ship-module``
ships (``module.json`` + ``actor.pt``). The policy is SAC's actor, run on the CPU with one
thread, taking the mean action (no sampling), exactly as ``modpilot eval`` does. With an
``actor.pt`` no SB3 is imported; an older folder with only ``model.zip`` loads through SB3.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .actor import ACTOR_FILE, Actor
from .contract import MODEL_FILE, Contract, ModuleError, check_contract, module_name, read_contract, resolve_module
from .observation import OBSERVATION_SIZE


def load_pilot(folder: str | Path, aircraft: str | None = None, mission: str | None = None):
    """The pilot of a module folder, by its contract's kind: a :class:`Policy` for a trained
    SAC module, a ``companion.guidance`` pilot for a guidance module. Every pilot has
    ``act(observation)``, ``reset(trim_throttle=None)``, ``name``, ``contract`` and
    ``last_inference_s``."""
    folder = resolve_module(folder)
    contract = read_contract(folder)
    if contract.kind == "guidance":
        from .guidance import load_guidance

        return load_guidance(folder, aircraft=aircraft, mission=mission)
    if contract.kind == "learned":
        from .learned import load_learned

        return load_learned(folder, aircraft=aircraft, mission=mission, contract=contract)
    if contract.kind == "residual":
        from .residual import load_residual

        return load_residual(folder, aircraft=aircraft, mission=mission)
    return Policy(folder, aircraft=aircraft, mission=mission)


# learner name (module.json "algo", `modpilot train --algo`) -> (package, class, pip name):
# the one table of learners, used by training.algorithms too
LEARNERS = {
    "sac": ("stable_baselines3", "SAC", "stable-baselines3"),
    "tqc": ("sb3_contrib", "TQC", "sb3-contrib"),
    "crossq": ("sb3_contrib", "CrossQ", "sb3-contrib"),
    "sbx-sac": ("sbx", "SAC", "sbx-rl"),  # JAX
    "sbx-crossq": ("sbx", "CrossQ", "sbx-rl"),
}


def learner_class(algo: str):
    """The SB3-style class of learner ``algo`` (what saved a module's model.zip); its library
    is imported only here, when asked for."""
    if algo not in LEARNERS:
        raise ModuleError(f"unknown learner {algo!r}: expected one of {list(LEARNERS)}")
    package, name, pip_name = LEARNERS[algo]
    try:
        library = __import__(package)
    except ImportError as exc:
        raise ModuleError(f"learner {algo!r} needs {pip_name}: pip install {pip_name}") from exc
    return getattr(library, name)


class Policy:
    def __init__(self, folder: str | Path, aircraft: str | None = None, mission: str | None = None):
        import torch

        torch.set_num_threads(1)
        self.folder = Path(folder)
        self.contract: Contract = read_contract(self.folder)
        if self.contract.kind != "sac":
            raise ModuleError(f"{self.folder} is a {self.contract.kind!r} module, not a trained actor: "
                              "open it with companion.policy.load_pilot")
        check_contract(self.contract, aircraft=aircraft, where=str(self.folder),
                       missions=None if mission is None else [mission])
        self.name = module_name(self.folder)
        self.last_inference_s = math.nan
        self._torch = torch
        self._actor = self._sb3 = None
        self._jax = False
        try:
            if (self.folder / ACTOR_FILE).is_file():
                self._actor = Actor(self.folder / ACTOR_FILE)
            elif (self.folder / MODEL_FILE).is_file():
                self._sb3 = learner_class(self.contract.algo).load(self.folder / MODEL_FILE, device="cpu")
                self._jax = self.contract.algo.startswith("sbx-")  # a flax actor: SBX's own predict
                if not self._jax:
                    self._sb3.actor.eval()
            else:
                raise ModuleError(f"module {self.folder} has neither {ACTOR_FILE} nor {MODEL_FILE}")
        except ModuleError:
            raise
        except Exception as exc:
            raise ModuleError(f"corrupt module weights in {self.folder}: {exc or type(exc).__name__}") from exc

    def reset(self, trim_throttle: float | None = None) -> None:
        """The module becomes active: a network keeps no state between decisions, nothing to clear."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic action (s_x, s_y, tau, rho) for a 100-value observation."""
        if observation.shape != (OBSERVATION_SIZE,):
            raise ValueError(f"observation of shape {observation.shape}: expected ({OBSERVATION_SIZE},)")
        started = time.perf_counter()
        if self._actor is not None:
            action = self._actor.act(observation)
        elif self._jax:
            action = self._sb3.predict(observation, deterministic=True)[0]
        else:  # SB3's actor directly (what predict(deterministic=True) does, without its preprocessing)
            with self._torch.no_grad():
                squashed = self._sb3.actor(self._torch.as_tensor(observation).unsqueeze(0), deterministic=True)
            action = self._sb3.policy.unscale_action(squashed.numpy()[0])
        self.last_inference_s = time.perf_counter() - started
        return np.asarray(action, dtype=np.float32)
