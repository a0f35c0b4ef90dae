"""A learned module: a trained network over estimated features decides every action.

A folder with ``module.json`` (``kind = "learned"``, ``features`` = the feature set of
``companion.features``, ``flight_mode`` = the vehicle mode it flies in) and ``network.pt``.
Each decision: the observation -> the feature set (state estimation only: the target's
track fit, the geometry in the heading frame, the pilot's own last actions) -> the network
-> the action (s_x, s_y, tau, rho), squashed into the action box. No guidance law, aim
point, speed schedule or control loop is in the loop; in the ``stabilised`` flight mode the
vehicle's own inner loops fly the attitude the action asks for (``sitl.stabilised``).

``network.pt`` holds plain tensors and lists (``torch.load(weights_only=True)``): the hidden
widths, the input normalisation (mean and spread of the training data), the action box
and the weights. Only torch is needed on board.

An *ensemble* (``modpilot ensemble``) is a learned module whose ``network.pt`` holds several
such networks over the same feature set -- e.g. iterates of a DAgger run, or runs of other
seeds: each decision is the mean of their actions (each squashed into the box, so the mean is
in it too). Members fitted to the same teacher err in different places (a DAgger run's iterates
fail different suite conditions); their mean errs where they agree.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .action import ACTION_HIGH, ACTION_LOW
from .contract import Contract, ModuleError, check_contract, module_name, read_contract
from .features import FeatureError, make_features
from .observation import OBSERVATION_SIZE

NETWORK_FILE = "network.pt"
NETWORK_FORMAT = 1  # one network
ENSEMBLE_FORMAT = 2  # several networks over one feature set, their actions averaged


def build_network(inputs: int, hidden: list[int]):
    """The MLP: ReLU hidden layers, 4 raw outputs (squashed by :func:`squash`)."""
    import torch

    layers, width = [], inputs
    for h in hidden:
        layers += [torch.nn.Linear(width, h), torch.nn.ReLU()]
        width = h
    layers.append(torch.nn.Linear(width, len(ACTION_LOW)))
    return torch.nn.Sequential(*layers)


def squash(raw):
    """Raw outputs -> the action box: tanh, then scaled to [low, high] per axis."""
    import torch

    low, high = torch.as_tensor(ACTION_LOW), torch.as_tensor(ACTION_HIGH)
    return low + (high - low) * (torch.tanh(raw) + 1.0) / 2.0


def _weights(net, hidden: list[int], mean, std) -> dict:
    """One network as network.pt holds it: widths, input normalisation, weights (plain tensors)."""
    import torch

    return {"hidden": list(hidden), "input_mean": torch.as_tensor(mean, dtype=torch.float32).clone(),
            "input_std": torch.as_tensor(std, dtype=torch.float32).clone(),
            "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()}}


def _save(path: Path, data: dict) -> None:
    import torch

    path = Path(path)
    tmp = path.with_suffix(".tmp")
    torch.save(data, tmp)
    tmp.replace(path)


def save_network(path: Path, net, features: str, hidden: list[int], mean: np.ndarray, std: np.ndarray) -> None:
    _save(path, {"format": NETWORK_FORMAT, "features": features, **_weights(net, hidden, mean, std)})


class Network:
    """The network of a learned module: normalise, forward, squash. ``Network.load(path)`` reads ``network.pt``."""

    def __init__(self, net, features: str, hidden: list[int], mean, std):
        import torch

        self._torch = torch
        self.net, self.features, self.hidden = net, features, list(hidden)
        self.mean = torch.as_tensor(mean, dtype=torch.float32)
        self.std = torch.as_tensor(std, dtype=torch.float32)

    @classmethod
    def load(cls, path: Path) -> "Network":
        """One network (an ensemble is refused: training continues from one network)."""
        network = load_network(path)
        if not isinstance(network, Network):
            raise ModuleError(f"{path}: an ensemble of {len(network.members)} networks, expected one network")
        return network

    @property
    def inputs(self) -> int:
        return len(self.mean)

    def save(self, path: Path) -> None:
        save_network(path, self.net, self.features, self.hidden, self.mean, self.std)

    def act(self, features: np.ndarray) -> np.ndarray:
        torch = self._torch
        with torch.no_grad():
            x = (torch.as_tensor(features, dtype=torch.float32) - self.mean) / self.std
            return squash(self.net(x.unsqueeze(0)))[0].numpy()


class Ensemble:
    """Several networks over one feature set; ``act`` is the mean of their actions."""

    def __init__(self, members: list[Network]):
        if len(members) < 2:
            raise ModuleError(f"an ensemble of {len(members)} network(s): expected at least 2")
        features = {m.features for m in members}
        inputs = {m.inputs for m in members}
        if len(features) > 1 or len(inputs) > 1:
            raise ModuleError(f"an ensemble's networks must share one feature set: got {sorted(features)} "
                              f"with {sorted(inputs)} inputs")
        self.members, self.features = list(members), members[0].features

    @property
    def inputs(self) -> int:
        return self.members[0].inputs

    def save(self, path: Path) -> None:
        _save(path, {"format": ENSEMBLE_FORMAT, "features": self.features,
                     "members": [_weights(m.net, m.hidden, m.mean, m.std) for m in self.members]})

    def act(self, features: np.ndarray) -> np.ndarray:
        return np.mean([m.act(features) for m in self.members], axis=0)


def _network_from(data: dict, features: str) -> Network:
    net = build_network(len(data["input_mean"]), list(data["hidden"]))
    net.load_state_dict(data["state_dict"])
    net.eval()
    return Network(net, features, data["hidden"], data["input_mean"], data["input_std"])


def load_network(path: Path) -> Network | Ensemble:
    """``network.pt``: one network (format 1) or an ensemble (format 2)."""
    import torch

    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
        if data.get("format") == NETWORK_FORMAT:
            return _network_from(data, data["features"])
        if data.get("format") == ENSEMBLE_FORMAT:
            return Ensemble([_network_from(member, data["features"]) for member in data["members"]])
        raise ModuleError(f"{path}: network format {data.get('format')!r}, this code reads {NETWORK_FORMAT} "
                          f"(a network) and {ENSEMBLE_FORMAT} (an ensemble)")
    except ModuleError:
        raise
    except Exception as exc:
        raise ModuleError(f"corrupt network {path}: {exc or type(exc).__name__}") from exc


class LearnedPilot:
    """A learned module as a pilot: ``act(observation) -> (s_x, s_y, tau, rho)``."""

    def __init__(self, network: Network | Ensemble, contract: Contract, agent_step_s: float = 0.2, name: str = "learned",
                 where: str = ""):
        import torch

        torch.set_num_threads(1)
        self.network, self.contract, self.name = network, contract, name
        self.flight_mode = contract.flight_mode
        self.action_repeat = int(contract.action_repeat)  # the decision period, in agent steps
        where = where or name
        if network.features != contract.features:
            raise ModuleError(f"learned module {where}: its network was trained on features "
                              f"{network.features!r}, module.json says {contract.features!r}")
        try:
            self.features = make_features(contract.features, agent_step_s)
        except FeatureError as exc:
            raise ModuleError(f"learned module {where}: {exc}") from exc
        if network.inputs != self.features.size:
            raise ModuleError(f"learned module {where}: the network takes {network.inputs} inputs, "
                              f"feature set {contract.features!r} has {self.features.size}")
        self.last_inference_s = math.nan
        self.reset()

    def reset(self, trim_throttle: float | None = None, held_throttle: float | None = None) -> None:
        """Active from here: its features start as at every training flight's start -- no track, the
        trim as an input and as the last actions' throttle. ``held_throttle`` (a handover's) is not
        used: the throttle the last module held (an approach closing at idle: 0.06) is no trim, and a
        network shown it as one leaves what it learned (a saturated dive, docs/results.md)."""
        self.features.reset(0.7 if trim_throttle is None else float(trim_throttle))
        self._held, self._held_steps = None, 0

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action for this agent step. The estimation sees every step; the network decides every
        ``action_repeat``-th (the contract's decision period) and its action is held in between."""
        if observation.shape != (OBSERVATION_SIZE,):
            raise ValueError(f"observation of shape {observation.shape}: expected ({OBSERVATION_SIZE},)")
        started = time.perf_counter()
        x = self.features(observation)
        if self._held is None or self._held_steps >= self.action_repeat:
            self._held, self._held_steps = self.network.act(x).astype(np.float32), 0
        self._held_steps += 1
        action = self._held.copy()
        self.features.record(action)
        self.last_inference_s = time.perf_counter() - started
        return action


def load_learned(folder: str | Path, aircraft: str | None = None, mission: str | None = None,
                 contract: Contract | None = None) -> LearnedPilot:
    """The pilot of a learned module folder (``module.json`` + ``network.pt``)."""
    from .missions import load_mission

    folder = Path(folder)
    contract = contract or read_contract(folder)
    check_contract(contract, aircraft=aircraft, where=str(folder))
    if mission is not None and mission not in contract.missions:  # a variant of its mission's kind flies too
        made_for = {load_mission(m).kind for m in contract.missions}
        if load_mission(mission).kind not in made_for:
            raise ModuleError(f"module {folder} does not match: made for {contract.missions}, requested {mission!r}")
    path = folder / NETWORK_FILE
    if not path.is_file():
        raise ModuleError(f"learned module {folder} has no {NETWORK_FILE}")
    flown = mission or (contract.missions[0] if contract.missions else None)
    step = load_mission(flown).agent_step_s if flown else 0.2
    return LearnedPilot(load_network(path), contract, step, module_name(folder), str(folder))
