"""Weight transfer (``modpilot train --init-from MODULE``): a new run starts from a module's networks.

The paper's Experiment 2 starts a run from another module's weights. Two kinds of source:

* a **run's module** (``RUN/module``: ``model.zip`` + ``module.json``): actor *and* critics
  are copied (the whole SB3 model, ``set_parameters(exact_match=True)``);
* a **shipped module** (``modules/paper/module1``: ``actor.pt`` + ``module.json``, no
  ``model.zip``): the actor's layers are copied from ``actor.pt`` (``latent_pi`` and ``mu``,
  what it holds); the log-std head and the critics start fresh.

:func:`check_source` runs before a run folder is made, so that a source that cannot be
transferred (a guidance law, another observation layout, other layer widths, another
learner) fails with both sides spelled out and leaves nothing behind.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from modpilot.companion.actor import ACTOR_FILE, read_actor

from .algorithms import PLAIN_ACTOR
from .config import TrainConfig
from .modules import MODEL_FILE, ModuleError, check_contract, load_model, read_contract


@dataclass(frozen=True)
class Source:
    """What :func:`transfer_weights` copies from: ``whole`` (model.zip) or ``actor`` (actor.pt)."""

    folder: Path
    what: str  # "whole" or "actor"


def _read_actor(path: Path) -> dict:
    try:
        return read_actor(path)
    except ValueError as exc:
        raise ModuleError(f"corrupt module weights: {exc}") from exc


def check_source(cfg: TrainConfig) -> Source:
    """The transferable weights of ``cfg.init_from``, or a :class:`ModuleError` saying why not."""
    folder = Path(cfg.init_from).expanduser()
    contract = read_contract(folder)
    check_contract(contract, where=str(folder))  # observation layout and action mapping
    kind = cfg.kind
    if contract.kind == "guidance":
        raise ModuleError(f"--init-from {folder}: a guidance module (a law with gains) has no network weights "
                          f"to transfer; learn from it with --imitate {folder}, or fly over it with "
                          f"--residual-over {folder}")
    if contract.kind != kind:
        raise ModuleError(f"--init-from {folder}: a {contract.kind!r} module, this run trains a {kind!r} one; "
                          "transfer needs the same kind")
    if (folder / MODEL_FILE).is_file():
        if contract.algo != cfg.algo:
            raise ModuleError(f"--init-from {folder}: learner {contract.algo!r} (its {MODEL_FILE}), this run "
                              f"--algo {cfg.algo}; train with --algo {contract.algo}")
        arch = contract.hyperparameters.get("net_arch")
        if arch is not None and list(arch) != list(cfg.net_arch):
            raise ModuleError(f"--init-from {folder}: its networks are {list(arch)}, this run's --net-arch "
                              f"{list(cfg.net_arch)}; transfer needs the same widths: pass --net-arch "
                              f"{' '.join(map(str, arch))}")
        return Source(folder, "whole")
    if not (folder / ACTOR_FILE).is_file():
        raise ModuleError(f"--init-from {folder}: neither {MODEL_FILE} nor {ACTOR_FILE} to take weights from")
    if not PLAIN_ACTOR[cfg.algo]:
        raise ModuleError(f"--init-from {folder}: {ACTOR_FILE} holds a plain SAC actor; a {cfg.algo} actor has "
                          f"layers it lacks (training.algorithms): train with --algo sac or tqc")
    data = _read_actor(folder / ACTOR_FILE)
    if list(data["net_arch"]) != list(cfg.net_arch):
        raise ModuleError(f"--init-from {folder}: its actor is {list(data['net_arch'])} ({ACTOR_FILE}), this "
                          f"run's --net-arch {list(cfg.net_arch)}; transfer needs the same widths: pass --net-arch "
                          f"{' '.join(map(str, data['net_arch']))}")
    return Source(folder, "actor")


def transfer_weights(model, source: Source) -> str:
    """Copy ``source``'s weights into the new SB3 ``model``; returns what was copied, in words."""
    if source.what == "whole":
        other, _ = load_model(source.folder)
        try:
            model.set_parameters(other.get_parameters(), exact_match=True, device="cpu")
        except Exception as exc:  # shape mismatches of many kinds
            raise ModuleError(f"--init-from {source.folder}: its {MODEL_FILE} does not fit this run's networks: "
                              f"{exc}") from exc
        return f"actor and critics from {source.folder / MODEL_FILE}"
    data = _read_actor(source.folder / ACTOR_FILE)
    observations, actions = int(model.observation_space.shape[0]), int(model.action_space.shape[0])
    if data["observation_size"] != observations or len(data["action_low"]) != actions:
        raise ModuleError(f"--init-from {source.folder}: its actor maps {data['observation_size']} inputs to "
                          f"{len(data['action_low'])} actions, this run's env {observations} to {actions}")
    if [float(x) for x in model.action_space.low] != list(data["action_low"]) or \
            [float(x) for x in model.action_space.high] != list(data["action_high"]):
        raise ModuleError(f"--init-from {source.folder}: its action box {data['action_low']}..{data['action_high']}, "
                          f"this run's {list(model.action_space.low)}..{list(model.action_space.high)}")
    state = data["state_dict"]
    for name in ("latent_pi", "mu"):
        part = {k[len(name) + 1:]: v for k, v in state.items() if k.startswith(name + ".")}
        try:
            getattr(model.actor, name).load_state_dict(part, strict=True)
        except RuntimeError as exc:
            raise ModuleError(f"--init-from {source.folder}: {ACTOR_FILE}'s {name} does not fit this run's "
                              f"actor: {exc}") from exc
    return f"actor from {source.folder / ACTOR_FILE} (critics fresh: a shipped module holds the actor alone)"


__all__ = ["Source", "check_source", "transfer_weights"]
