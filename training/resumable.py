"""An env whose flight in progress can be checkpointed: its start and its actions, replayed on restore.

JSBSim's state cannot be pickled, but a flight is a pure function of how its episode began (the
seed, or the env's generator state before the reset) and the actions flown since: the world is
bit-for-bit reproducible (docs/architecture.md). :class:`Resumable` keeps both; ``snapshot()``
returns them (a few kB per 1,000 steps), ``restore(snapshot)`` resets the env the same way and
flies the same actions, and returns the observation the learner had -- so an on-policy learner
resumed at a rollout boundary continues exactly, with no flight cut short (``training.ppo``).
"""
from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np


class Resumable(gym.Wrapper):
    """Records the start and the actions of the current episode; replays them on ``restore``."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self._start: dict[str, Any] | None = None
        self._actions: list[np.ndarray] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._start = {"seed": int(seed), "options": options}
        else:  # the env's own generator goes on: its state now determines the episode
            self._start = {"rng": copy.deepcopy(self.env.unwrapped.np_random.bit_generator.state), "options": options}
        self._actions = []
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        self._actions.append(np.array(action, dtype=np.float32, copy=True))
        return self.env.step(action)

    def snapshot(self) -> dict[str, Any]:
        """How the current episode began and what it has flown (picklable)."""
        if self._start is None:
            raise RuntimeError("snapshot before the first reset: nothing has flown")
        actions = np.stack(self._actions) if self._actions else np.zeros((0,) + self.action_space.shape, np.float32)
        return {"start": copy.deepcopy(self._start), "actions": actions}

    def restore(self, snapshot: dict[str, Any]) -> np.ndarray:
        """Fly the snapshot's episode again up to where it was; returns its last observation."""
        start = snapshot["start"]
        if "seed" in start:
            obs, _ = self.reset(seed=start["seed"], options=start["options"])
        else:
            generator = np.random.Generator(np.random.PCG64())
            generator.bit_generator.state = copy.deepcopy(start["rng"])
            self.env.unwrapped.np_random = generator
            obs, _ = self.reset(options=start["options"])
        for action in snapshot["actions"]:
            obs, _, terminated, truncated, _ = self.step(action)
            if terminated or truncated:
                raise RuntimeError("the replayed flight ended before its snapshot did: the env is not deterministic "
                                   "(a changed mission, scenario or aircraft file?)")
        return obs


__all__ = ["Resumable"]
