"""A module as the companion flies it: contract checked, actions deterministic.

``load_pilot`` opens any module folder: it reads the folder's contract once and hands it to the
loader of its kind (``companion.kinds``: a trained SAC actor here, a guidance law in
``companion.guidance``, a residual in ``companion.residual``, a learned network in
``companion.learned``).

Modules are the folders ``modpilot train`` writes (``module.json`` + ``actor.pt``, the actor
alone, + ``model.zip``, the whole SB3 model for transfer learning) or ``modpilot ship-module``
ships (``module.json`` + ``actor.pt``). The policy is SAC's actor, run on the CPU with one
thread, taking the mean action (no sampling), exactly as ``modpilot eval`` does. With an
``actor.pt`` no SB3 is imported; an older folder with only ``model.zip`` loads through SB3.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .actor import ACTOR_FILE, Actor
from .contract import MODEL_FILE, Contract, ModuleError, check_contract, module_name, read_contract, resolve_module
from .kinds import loader
from .observation import OBSERVATION_SIZE


def load_pilot(folder: str | Path, aircraft: str | None = None, mission: str | None = None):
    """The pilot of a module folder, by its contract's kind (``companion.kinds``): a :class:`Policy`
    for a trained SAC module, a ``companion.guidance`` pilot for a guidance module, ... Every pilot
    has ``act(observation)``, ``reset(trim_throttle=None, held_throttle=None)``, ``name``, ``contract``
    and ``last_inference_s``. ``reset``: the module becomes active -- ``trim_throttle`` the flight's
    trim, ``held_throttle`` the throttle the previous module held at a handover (None at the flight's
    start); a guidance law starts from the held throttle (bumpless), a learned module from the trim,
    as every one of its training flights did."""
    folder = resolve_module(folder)
    contract = read_contract(folder)
    return loader(contract.kind)(folder, aircraft=aircraft, mission=mission, contract=contract)


@dataclass(frozen=True)
class Learner:
    """One learner of ``modpilot train --algo``: where its class lives and what its actor is."""

    package: str  # the Python package that holds the class
    cls: str  # the class's name there
    pip_name: str  # what to install for it
    plain_actor: bool  # actor.pt can hold its actor (SAC's MLP + mu head; no batch renorm, no flax)
    jax: bool = False  # a flax actor: SBX's own predict flies it
    target_networks: bool = True  # takes SAC's tau (CrossQ has no target networks)


# learner name (module.json "algo", `modpilot train --algo`) -> Learner: the one table of learners,
# used by training.algorithms too
LEARNERS = {
    "sac": Learner("stable_baselines3", "SAC", "stable-baselines3", plain_actor=True),
    "tqc": Learner("sb3_contrib", "TQC", "sb3-contrib", plain_actor=True),
    "crossq": Learner("sb3_contrib", "CrossQ", "sb3-contrib", plain_actor=False, target_networks=False),
    "ppo": Learner("stable_baselines3", "PPO", "stable-baselines3", plain_actor=True, target_networks=False),
    "sbx-sac": Learner("sbx", "SAC", "sbx-rl", plain_actor=False, jax=True),  # JAX
    "sbx-crossq": Learner("sbx", "CrossQ", "sbx-rl", plain_actor=False, jax=True, target_networks=False),
}


def learner(algo: str) -> Learner:
    """The row of learner ``algo``; an unknown name is a :class:`ModuleError`."""
    if algo not in LEARNERS:
        raise ModuleError(f"unknown learner {algo!r}: expected one of {list(LEARNERS)}")
    return LEARNERS[algo]


def learner_class(algo: str):
    """The SB3-style class of learner ``algo`` (what saved a module's model.zip); its library
    is imported only here, when asked for."""
    row = learner(algo)
    try:
        library = __import__(row.package)
    except ImportError as exc:
        raise ModuleError(f"learner {algo!r} needs {row.pip_name}: pip install {row.pip_name}") from exc
    return getattr(library, row.cls)


class Policy:
    def __init__(self, folder: str | Path, aircraft: str | None = None, mission: str | None = None,
                 contract: Contract | None = None):
        import torch

        torch.set_num_threads(1)
        self.folder = Path(folder)
        self.contract: Contract = contract or read_contract(self.folder)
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
                self._jax = learner(self.contract.algo).jax  # a flax actor: SBX's own predict
                if not self._jax:
                    self._sb3.actor.eval()
            else:
                raise ModuleError(f"module {self.folder} has neither {ACTOR_FILE} nor {MODEL_FILE}")
        except ModuleError:
            raise
        except Exception as exc:
            raise ModuleError(f"corrupt module weights in {self.folder}: {exc or type(exc).__name__}") from exc

    def reset(self, trim_throttle: float | None = None, held_throttle: float | None = None) -> None:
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
