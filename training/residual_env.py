"""Training a residual module (``companion.residual``): the env's action is a correction.

``ResidualEnv(MissionEnv(...), base, scale)`` flies ``base`` (any pilot, e.g. the guidance
law) and adds ``scale x a`` to its command, where ``a`` in [-1, 1]^4 is what SAC chooses
(``companion.residual.combine``: the formula the module flies on board).
The observation, rewards and ends are the mission env's, unchanged. A policy that outputs
zero flies exactly the base, so SAC starts from the base's competence.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np

from modpilot.companion.policy import load_pilot
from modpilot.companion.residual import ResidualPilot, combine, write_residual

from .env import MissionEnv

BASE_FOLDER = "base"


class ResidualEnv(gym.Wrapper):
    def __init__(self, env: MissionEnv, base_folder: str | Path, scale):
        super().__init__(env)
        self.base = load_pilot(base_folder)
        self.scale = np.asarray(scale, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
        self._obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        trim = self.env.unwrapped.world.trim
        self.base.reset(trim_throttle=trim.throttle_norm if trim else None)
        self._obs = obs
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(combine(self.base.act(self._obs), action, self.scale))
        self._obs = obs
        return obs, reward, terminated, truncated, info


def residual_pilot(model, base_folder: str | Path, scale) -> ResidualPilot:
    """The model being trained, flown as its module will fly (deterministic correction)."""
    return ResidualPilot(load_pilot(base_folder), lambda obs: model.predict(obs, deterministic=True)[0], scale,
                         name="training")


def finish_residual_module(folder: Path, base_folder: str | Path, scale) -> None:
    """Make ``folder`` (module.json + actor.pt written) a self-contained residual module."""
    target = Path(folder) / BASE_FOLDER
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(Path(base_folder), target)
    write_residual(folder, BASE_FOLDER, scale)
