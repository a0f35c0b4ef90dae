"""A module's policy network on its own: SB3's SAC actor as plain torch, no SB3 at flight time.

``actor.pt`` holds the actor's weights (``latent_pi`` MLP and the ``mu`` head; the log-std
head is not needed to act deterministically), its layer sizes and the action box, saved
with ``torch.save`` and read back with ``weights_only=True``. The deterministic action is
SAC's: ``a = low + (tanh(mu(latent_pi(s))) + 1) / 2 * (high - low)`` -- what
``SAC.predict(deterministic=True)`` computes (tested equal).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

ACTOR_FILE = "actor.pt"
ACTOR_FORMAT = "modpilot-actor-1"


def export_actor(model, path: str | Path) -> Path:
    """Write the actor of an SB3 SAC ``model`` to ``path`` (a few hundred kB)."""
    import torch

    actor = model.actor
    state = {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()
             if k.startswith(("latent_pi.", "mu."))}
    sizes = [m.out_features for m in actor.latent_pi if isinstance(m, torch.nn.Linear)]
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": ACTOR_FORMAT, "observation_size": int(model.observation_space.shape[0]),
                "net_arch": sizes, "activation": "relu",
                "action_low": [float(x) for x in model.action_space.low],
                "action_high": [float(x) for x in model.action_space.high], "state_dict": state}, tmp)
    tmp.replace(path)
    return path


def read_actor(path: str | Path) -> dict:
    """The contents of an ``actor.pt`` (layer sizes, action box, ``state_dict``); a ``ValueError``
    that says what is wrong with a file that is not one."""
    import torch

    path = Path(path)
    if path.stat().st_size == 0:
        raise ValueError(f"{path}: empty file (0 bytes); expected a {ACTOR_FORMAT} file written by "
                         "`modpilot train` or `modpilot ship-module`")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # zip / pickle errors of many kinds
        raise ValueError(f"{path}: not readable as a {ACTOR_FORMAT} file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(data, dict) or data.get("format") != ACTOR_FORMAT:
        raise ValueError(f"{path}: not a {ACTOR_FORMAT} file")
    return data


class Actor:
    """The deterministic policy of an ``actor.pt``; ``act`` takes and returns numpy arrays."""

    def __init__(self, path: str | Path):
        import torch

        data = read_actor(path)
        layers, width = [], data["observation_size"]
        for size in data["net_arch"]:
            layers += [torch.nn.Linear(width, size), torch.nn.ReLU()]
            width = size
        self.latent_pi = torch.nn.Sequential(*layers)
        self.mu = torch.nn.Linear(width, len(data["action_low"]))
        net = torch.nn.Module()
        net.latent_pi, net.mu = self.latent_pi, self.mu
        net.load_state_dict(data["state_dict"], strict=True)
        net.eval()
        self.observation_size = data["observation_size"]
        self.net_arch = list(data["net_arch"])
        self.low = np.asarray(data["action_low"], dtype=np.float32)
        self.high = np.asarray(data["action_high"], dtype=np.float32)
        self._torch = torch

    def act(self, observation: np.ndarray) -> np.ndarray:
        with self._torch.no_grad():
            squashed = self._torch.tanh(self.mu(self.latent_pi(
                self._torch.as_tensor(observation, dtype=self._torch.float32).unsqueeze(0))))[0].numpy()
        return self.low + (squashed + 1.0) * 0.5 * (self.high - self.low)
