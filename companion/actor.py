"""A module's policy network on its own: an SB3 actor as plain torch, no SB3 at flight time.

``actor.pt`` holds the actor's weights (the ``latent_pi`` MLP and the ``mu`` head; the log-std
is not needed to act deterministically), its layer sizes and activation, the action box and how
the head's output maps into it, saved with ``torch.save`` and read back with ``weights_only=True``:

* ``"output": "tanh"`` (SAC and its siblings; files without the field): ``a = low + (tanh(mu) + 1)
  / 2 * (high - low)`` -- what ``SAC.predict(deterministic=True)`` computes;
* ``"output": "clip"`` (PPO): ``a = clip(mu, low, high)`` -- what ``PPO.predict(deterministic=True)``
  computes (its Gaussian's mean, clipped to the box), with PPO's ``tanh`` activations.

Both are tested equal to SB3's own predict.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

ACTOR_FILE = "actor.pt"
ACTOR_FORMAT = "modpilot-actor-1"


def export_actor(model, path: str | Path) -> Path:
    """Write the actor of an SB3 SAC-like or PPO ``model`` to ``path`` (a few hundred kB)."""
    import torch

    if hasattr(model, "actor"):  # SAC, TQC: latent_pi + mu, squashed into the box
        actor = model.actor
        state = {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()
                 if k.startswith(("latent_pi.", "mu."))}
        hidden, output = actor.latent_pi, "tanh"
    else:  # PPO: the policy's MLP and its action head, the mean clipped to the box
        policy = model.policy
        hidden, output = policy.mlp_extractor.policy_net, "clip"
        state = {f"latent_pi.{k}": v.detach().cpu().clone() for k, v in hidden.state_dict().items()}
        state.update({f"mu.{k}": v.detach().cpu().clone() for k, v in policy.action_net.state_dict().items()})
    sizes = [m.out_features for m in hidden if isinstance(m, torch.nn.Linear)]
    activations = {type(m).__name__.lower() for m in hidden if not isinstance(m, torch.nn.Linear)}
    if not activations <= {"relu", "tanh"} or len(activations) > 1:
        raise ValueError(f"actor activation {sorted(activations)}: expected ReLU or Tanh throughout")
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": ACTOR_FORMAT, "observation_size": int(model.observation_space.shape[0]),
                "net_arch": sizes, "activation": activations.pop() if activations else "relu", "output": output,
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
        activation = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}.get(data.get("activation", "relu"))
        self.output = data.get("output", "tanh")
        if activation is None or self.output not in ("tanh", "clip"):
            raise ValueError(f"{path}: activation {data.get('activation')!r}, output {self.output!r}: expected relu "
                             "or tanh, and tanh or clip")
        layers, width = [], data["observation_size"]
        for size in data["net_arch"]:
            layers += [torch.nn.Linear(width, size), activation()]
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
            mean = self.mu(self.latent_pi(self._torch.as_tensor(observation, dtype=self._torch.float32).unsqueeze(0)))
        if self.output == "clip":
            return np.clip(mean[0].numpy(), self.low, self.high)
        squashed = self._torch.tanh(mean)[0].numpy()
        return self.low + (squashed + 1.0) * 0.5 * (self.high - self.low)
