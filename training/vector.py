"""N envs stepped together: SB3's ``VecEnv`` for every learner that gathers experience.

``make_vec_env(factory, envs=N, workers=W)``:

* ``workers=1`` -- the N envs in this process, stepped one after another (SB3's ``DummyVecEnv``):
  no inter-process traffic, the policy's forward pass batched over N observations;
* ``workers=W > 1`` -- :class:`BatchedSubprocVecEnv`: W worker processes, each holding its share of
  the N envs and stepping them in a batch, so one round trip per worker per step instead of one
  per env (SB3's ``SubprocVecEnv`` is W = N). Env i is the same env in either layout: the same
  seeds give the same flights (tests/training/test_vector.py).

``factory(i)`` builds env i (it must be picklable for workers > 1: a module-level function or a
``functools.partial`` of one). Env i's first reset is seeded ``seed + i`` (``VecEnv.seed``); later
episodes draw from that env's own generator, as a single env's do.

A worker that dies (killed, out of memory) ends the step with :class:`RolloutWorkerDied`, one
line naming the worker, its pid and exit code; the training run stops and a resume continues
from its last checkpoint.
"""
from __future__ import annotations

import multiprocessing as mp
import os
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

MAX_ENVS_PER_CORE = 8  # --envs: more than this per core only adds memory and switching


class RolloutWorkerDied(RuntimeError):
    """A worker process of a vectorised env ended while the learner waited on it."""


def check_envs(envs: int, workers: int = 1, cores: int | None = None) -> None:
    """Refuse a number of envs or workers that cannot run (ValueError, one line)."""
    cores = cores or os.cpu_count() or 1
    if isinstance(envs, bool) or not isinstance(envs, int) or envs < 1:
        raise ValueError(f"envs={envs!r}: expected a whole number of envs >= 1")
    if envs > cores * MAX_ENVS_PER_CORE:
        raise ValueError(f"envs={envs}: more than {MAX_ENVS_PER_CORE} per core ({cores} cores: at most "
                         f"{cores * MAX_ENVS_PER_CORE}); more envs would only share the same cores")
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= envs:
        raise ValueError(f"workers={workers!r}: expected 1 to envs ({envs}) processes")


def make_vec_env(factory: Callable[[int], gym.Env], envs: int, workers: int = 1) -> VecEnv:
    """``envs`` envs from ``factory`` in ``workers`` processes (1: this one)."""
    check_envs(envs, workers)
    if workers == 1:
        return DummyVecEnv([(lambda i=i: factory(i)) for i in range(envs)])
    return BatchedSubprocVecEnv(factory, envs, workers)


def _shares(envs: int, workers: int) -> list[list[int]]:
    """Env indices per worker, contiguous and as even as can be (10 in 3: 4, 3, 3)."""
    base, extra = divmod(envs, workers)
    out, start = [], 0
    for w in range(workers):
        n = base + (1 if w < extra else 0)
        out.append(list(range(start, start + n)))
        start += n
    return out


def _worker(remote, parent_remote, factory_wrapper, indices: list[int]) -> None:  # pragma: no cover - child
    parent_remote.close()
    factory = factory_wrapper.var
    envs = [factory(i) for i in indices]
    seeds: list[int | None] = [None] * len(envs)
    options: list[dict] = [{} for _ in envs]
    try:
        while True:
            cmd, data = remote.recv()
            if cmd == "step":
                results = []
                for env, action in zip(envs, data):
                    obs, reward, terminated, truncated, info = env.step(action)
                    done = terminated or truncated
                    info["TimeLimit.truncated"] = truncated and not terminated
                    reset_info = {}
                    if done:  # SB3's VecEnv convention: the last observation in info, the next episode begun
                        info["terminal_observation"] = obs
                        obs, reset_info = env.reset()
                    results.append((obs, reward, done, info, reset_info))
                remote.send(results)
            elif cmd == "reset":
                out = []
                for k, env in enumerate(envs):
                    obs, info = env.reset(seed=seeds[k], **({"options": options[k]} if options[k] else {}))
                    out.append((obs, info))
                seeds = [None] * len(envs)
                remote.send(out)
            elif cmd == "seed":
                seeds = list(data)
                remote.send(None)
            elif cmd == "options":
                options = list(data)
                remote.send(None)
            elif cmd == "get_attr":
                remote.send([getattr(envs[k], data) for k in range(len(envs))])
            elif cmd == "set_attr":
                name, values = data
                for env, value in zip(envs, values):
                    setattr(env, name, value)
                remote.send(None)
            elif cmd == "env_method":
                name, args, kwargs, which = data
                remote.send([getattr(envs[k], name)(*args, **kwargs) for k in which])
            elif cmd == "is_wrapped":
                from stable_baselines3.common.env_util import is_wrapped

                remote.send([is_wrapped(env, data) for env in envs])
            elif cmd == "close":
                for env in envs:
                    env.close()
                remote.close()
                return
            else:
                raise NotImplementedError(cmd)
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass


class BatchedSubprocVecEnv(VecEnv):
    """N envs in W worker processes, each stepping its share of the envs in one round trip."""

    def __init__(self, factory: Callable[[int], gym.Env], envs: int, workers: int, start_method: str | None = None):
        self.waiting, self.closed = False, False
        self._shares = _shares(envs, workers)
        context = mp.get_context(start_method or ("forkserver" if "forkserver" in mp.get_all_start_methods()
                                                  else "spawn"))
        self.remotes, self.processes = [], []
        for w, indices in enumerate(self._shares):
            remote, work_remote = context.Pipe()
            process = context.Process(target=_worker, args=(work_remote, remote, CloudpickleWrapper(factory), indices),
                                      daemon=True, name=f"modpilot-rollout-{w}")
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        self.remotes[0].send(("get_attr", "observation_space"))
        observation_space = self._receive(0)[0]
        self.remotes[0].send(("get_attr", "action_space"))
        action_space = self._receive(0)[0]
        super().__init__(envs, observation_space, action_space)

    # ------------------------------------------------------------------ transport
    def _receive(self, w: int):
        try:
            return self.remotes[w].recv()
        except (EOFError, ConnectionResetError, BrokenPipeError):
            process = self.processes[w]
            process.join(timeout=1.0)
            self.closed = True
            raise RolloutWorkerDied(f"rollout worker {w} (pid {process.pid}, envs {self._shares[w][0]}-"
                                    f"{self._shares[w][-1]}) died (exit code {process.exitcode}) while the learner "
                                    "waited on it") from None

    def _send(self, w: int, message) -> None:
        try:
            self.remotes[w].send(message)
        except (BrokenPipeError, ConnectionResetError, EOFError):
            self._receive(w)  # names the worker

    def _gather(self) -> list:
        out = []
        for w in range(len(self.remotes)):
            out.extend(self._receive(w))
        return out

    # ------------------------------------------------------------------ VecEnv
    def step_async(self, actions: np.ndarray) -> None:
        for w, indices in enumerate(self._shares):
            self._send(w, ("step", [actions[i] for i in indices]))
        self.waiting = True

    def step_wait(self):
        results = self._gather()
        self.waiting = False
        obs, rewards, dones, infos, reset_infos = zip(*results)
        for i, done in enumerate(dones):
            if done:
                self.reset_infos[i] = reset_infos[i]
        return (np.stack(obs), np.asarray(rewards, dtype=np.float32), np.asarray(dones, dtype=bool), list(infos))

    def reset(self):
        for w, indices in enumerate(self._shares):
            self._send(w, ("seed", [self._seeds[i] for i in indices]))
        for w in range(len(self.remotes)):
            self._receive(w)
        if any(self._options):
            for w, indices in enumerate(self._shares):
                self._send(w, ("options", [self._options[i] for i in indices]))
            for w in range(len(self.remotes)):
                self._receive(w)
        for w in range(len(self.remotes)):
            self._send(w, ("reset", None))
        results = self._gather()
        obs, self.reset_infos = zip(*results)
        self.reset_infos = list(self.reset_infos)
        self._reset_seeds()
        self._reset_options()
        return np.stack(obs)

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            try:
                self._gather()
            except RolloutWorkerDied:
                pass
        for w in range(len(self.remotes)):
            try:
                self.remotes[w].send(("close", None))
            except (BrokenPipeError, ConnectionResetError, EOFError):
                pass
        for process in self.processes:
            process.join(timeout=5.0)
            if process.is_alive():
                process.terminate()
        self.closed = True

    def _by_worker(self, indices) -> dict[int, list[int]]:
        wanted = set(self._get_indices(indices))
        return {w: [k for k, i in enumerate(share) if i in wanted] for w, share in enumerate(self._shares)
                if any(i in wanted for i in share)}

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        wanted = self._get_indices(indices)
        values = []
        for w in range(len(self.remotes)):
            self._send(w, ("get_attr", attr_name))
        for w in range(len(self.remotes)):
            values.extend(self._receive(w))
        return [values[i] for i in wanted]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        wanted = set(self._get_indices(indices))
        current = self.get_attr(attr_name)
        for w, share in enumerate(self._shares):
            self._send(w, ("set_attr", (attr_name, [value if i in wanted else current[i] for i in share])))
        for w in range(len(self.remotes)):
            self._receive(w)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        out = []
        targets = self._by_worker(indices)
        for w, which in targets.items():
            self._send(w, ("env_method", (method_name, method_args, method_kwargs, which)))
        for w in targets:
            out.extend(self._receive(w))
        return out

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        wanted = self._get_indices(indices)
        flags = []
        for w in range(len(self.remotes)):
            self._send(w, ("is_wrapped", wrapper_class))
        for w in range(len(self.remotes)):
            flags.extend(self._receive(w))
        return [flags[i] for i in wanted]

    def _get_indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices


__all__ = ["BatchedSubprocVecEnv", "MAX_ENVS_PER_CORE", "RolloutWorkerDied", "check_envs", "make_vec_env"]
