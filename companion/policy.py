"""A trained module as the companion flies it: contract checked, actions deterministic.

Modules are the folders ``modpilot train`` writes (``model.zip`` + ``module.json``). The
policy network is SB3's SAC actor; the companion runs it on the CPU with one thread and
takes the mean action (no sampling), exactly as ``modpilot eval`` does.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .contract import MODEL_FILE, Contract, ModuleError, check_contract, read_contract
from .observation import OBSERVATION_SIZE


class Policy:
    def __init__(self, folder: str | Path, aircraft: str | None = None, mission: str | None = None):
        import torch
        from stable_baselines3 import SAC

        torch.set_num_threads(1)
        self.folder = Path(folder)
        self.contract: Contract = read_contract(self.folder)
        check_contract(self.contract, aircraft=aircraft, where=str(self.folder),
                       missions=None if mission is None else [mission])
        try:
            self.model = SAC.load(self.folder / MODEL_FILE, device="cpu")
        except Exception as exc:
            raise ModuleError(f"corrupt module model {self.folder / MODEL_FILE}: {exc}") from exc
        self.name = self.folder.parent.name if self.folder.name == "module" else self.folder.name
        self.last_inference_s = math.nan
        self._torch = torch
        self._actor = self.model.actor
        self._actor.eval()

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic action (s_x, s_y, tau, rho) for a 100-value observation."""
        if observation.shape != (OBSERVATION_SIZE,):
            raise ValueError(f"observation of shape {observation.shape}: expected ({OBSERVATION_SIZE},)")
        started = time.perf_counter()
        # SB3's actor directly (what ``predict(deterministic=True)`` does, without its
        # per-call preprocessing): the tanh-squashed mean, rescaled to the action box.
        with self._torch.no_grad():
            squashed = self._actor(self._torch.as_tensor(observation).unsqueeze(0), deterministic=True)
        action = self.model.policy.unscale_action(squashed.numpy()[0])
        self.last_inference_s = time.perf_counter() - started
        return np.asarray(action, dtype=np.float32)
