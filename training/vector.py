"""N envs stepped together: SB3's ``VecEnv`` for every learner that gathers experience.

``make_vec_env(factory, envs=N, workers=W)``:

* ``workers=1`` -- the N envs in this process, stepped one after another (SB3's ``DummyVecEnv``):
  no inter-process traffic, the policy's forward pass batched over N observations;
* ``workers=W > 1`` -- :class:`BatchedSubprocVecEnv`: W workers, each holding its share of the N
  envs and stepping them in a batch -- this process (which would otherwise wait) and W - 1 worker
  processes, one round trip per worker per step instead of one per env (SB3's ``SubprocVecEnv``
  is W = N processes beside an idle learner);
* on Ray -- ``training.ray_workers.RayVecEnv``: the same shards as W Ray actors on the cluster
  ``connect`` joined (docs/cluster.md).

Env i is the same env in every layout: the same seeds give the same flights
(tests/training/test_vector.py).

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
import time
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


BACKENDS = ("local", "ray")  # where the workers run: local processes, or Ray actors (training.ray_workers)


def make_vec_env(factory: Callable[[int], gym.Env], envs: int, workers: int = 1) -> VecEnv:
    """``envs`` envs from ``factory`` in ``workers`` local workers (1: this process alone); on Ray:
    ``training.ray_workers.ray_vec_env``."""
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


def _packed(array: np.ndarray) -> tuple:
    array = np.ascontiguousarray(array)
    return array.dtype.str, array.shape, array.tobytes()


def _unpacked(packed: tuple) -> np.ndarray:
    dtype, shape, data = packed
    return np.frombuffer(data, dtype=dtype).reshape(shape)


class _Shard:
    """A worker's share of the envs (indices ``indices`` of the whole), stepped in a batch: what a worker
    process or a Ray actor holds. Each method answers one request of the learner."""

    def __init__(self, factory: Callable[[int], gym.Env], indices: list[int]):
        self.envs = [factory(i) for i in indices]

    def step(self, actions: tuple) -> tuple:
        """One step of every env of the shard. Arrays travel as (dtype, shape, bytes): pickling a numpy
        array costs ~10 us, which at 4 envs a worker was a third of a round trip."""
        actions = _unpacked(actions)
        observations, rewards, dones, infos, reset_infos = [], [], [], [], {}
        for k, (env, action) in enumerate(zip(self.envs, actions)):
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:  # SB3's VecEnv convention: the last observation in info, the next episode begun
                info["terminal_observation"] = obs
                obs, reset_infos[k] = env.reset()
            observations.append(obs)
            rewards.append(float(reward))
            dones.append(bool(done))
            infos.append(info)
        return _packed(np.stack(observations)), rewards, dones, infos, reset_infos

    def reset(self, seeds: list, options: list) -> list[tuple]:
        return [env.reset(seed=seed, **({"options": option} if option else {}))
                for env, seed, option in zip(self.envs, seeds, options)]

    def get_attr(self, name: str) -> list:
        return [getattr(env, name) for env in self.envs]

    def set_attr(self, name: str, values: list) -> None:
        for env, value in zip(self.envs, values):
            setattr(env, name, value)

    def env_method(self, name: str, args, kwargs, which: list[int]) -> list:
        return [getattr(self.envs[k], name)(*args, **kwargs) for k in which]

    def is_wrapped(self, wrapper_class) -> list[bool]:
        from stable_baselines3.common.env_util import is_wrapped

        return [is_wrapped(env, wrapper_class) for env in self.envs]

    def cpu_s(self) -> float:
        """CPU seconds (user + system) this worker's process has used."""
        return time.process_time()

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _worker(remote, parent_remote, factory_wrapper, indices: list[int]) -> None:  # pragma: no cover - child
    parent_remote.close()
    shard = _Shard(factory_wrapper.var, indices)
    try:
        while True:
            method, args = remote.recv()
            remote.send(getattr(shard, method)(*args))
            if method == "close":
                remote.close()
                return
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass


class ShardedVecEnv(VecEnv):
    """N envs in W workers, each stepping its share (a :class:`_Shard`) in one round trip per request.
    Subclasses say how a request reaches a worker (``_submit``) and how its answer comes back (``_answer``)."""

    def _start(self, envs: int, workers: int) -> None:
        self.waiting, self.closed = False, False
        self.shares = _shares(envs, workers)
        observation_space = self._ask(0, "get_attr", "observation_space")[0]
        action_space = self._ask(0, "get_attr", "action_space")[0]
        super().__init__(envs, observation_space, action_space)

    def _submit(self, w: int, method: str, *args):
        raise NotImplementedError

    def _answer(self, w: int, ticket):
        raise NotImplementedError

    def _ask(self, w: int, method: str, *args):
        return self._answer(w, self._submit(w, method, *args))

    def _ask_all(self, method: str, per_worker=lambda w, share: ()) -> list:
        tickets = [self._submit(w, method, *per_worker(w, share)) for w, share in enumerate(self.shares)]
        return [self._answer(w, t) for w, t in enumerate(tickets)]

    def _died(self, w: int, detail: str) -> RolloutWorkerDied:
        self.closed = True
        share = self.shares[w]
        return RolloutWorkerDied(f"rollout worker {w} ({detail}, envs {share[0]}-{share[-1]}) died while the "
                                 "learner waited on it")

    # ------------------------------------------------------------------ VecEnv
    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        self._tickets = [self._submit(w, "step", _packed(actions[share[0]:share[-1] + 1]))
                         for w, share in enumerate(self.shares)]
        self.waiting = True

    def step_wait(self):
        answers = [self._answer(w, t) for w, t in enumerate(self._tickets)]
        self.waiting = False
        obs, rewards, dones, infos = [], [], [], []
        for share, (packed, r, d, i, reset_infos) in zip(self.shares, answers):
            obs.append(_unpacked(packed))
            rewards += r
            dones += d
            infos += i
            for k, reset_info in reset_infos.items():
                self.reset_infos[share[k]] = reset_info
        return (np.concatenate(obs), np.asarray(rewards, dtype=np.float32), np.asarray(dones, dtype=bool), infos)

    def reset(self):
        results = [r for rs in self._ask_all("reset", lambda w, share: ([self._seeds[i] for i in share],
                                                                         [self._options[i] for i in share]))
                   for r in rs]
        obs, infos = zip(*results)
        self.reset_infos = list(infos)
        self._reset_seeds()
        self._reset_options()
        return np.stack(obs)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        values = [v for vs in self._ask_all("get_attr", lambda w, share: (attr_name,)) for v in vs]
        return [values[i] for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        wanted = set(self._get_indices(indices))
        current = self.get_attr(attr_name)
        self._ask_all("set_attr", lambda w, share: (attr_name, [value if i in wanted else current[i] for i in share]))

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        wanted = set(self._get_indices(indices))
        targets = {w: [k for k, i in enumerate(share) if i in wanted] for w, share in enumerate(self.shares)}
        tickets = {w: self._submit(w, "env_method", method_name, method_args, method_kwargs, which)
                   for w, which in targets.items() if which}
        return [v for w, t in tickets.items() for v in self._answer(w, t)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        flags = [f for fs in self._ask_all("is_wrapped", lambda w, share: (wrapper_class,)) for f in fs]
        return [flags[i] for i in self._get_indices(indices)]

    def worker_cpu_s(self) -> float:
        """CPU seconds the workers have used (asked of each: one round trip)."""
        return float(sum(self._ask_all("cpu_s")))

    def _get_indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices


class BatchedSubprocVecEnv(ShardedVecEnv):
    """N envs in W workers on the local machine: the first share in this process (it would wait idle for the
    others otherwise), the other W - 1 in worker processes, each stepping its share in one round trip;
    the remote shards step while the local one does."""

    def __init__(self, factory: Callable[[int], gym.Env], envs: int, workers: int, start_method: str | None = None):
        context = mp.get_context(start_method or ("forkserver" if "forkserver" in mp.get_all_start_methods()
                                                  else "spawn"))
        shares = _shares(envs, workers)
        self.remotes, self.processes = [None], [None]  # worker 0 is this process
        for w, indices in enumerate(shares[1:], start=1):
            remote, work_remote = context.Pipe()
            process = context.Process(target=_worker, args=(work_remote, remote, CloudpickleWrapper(factory), indices),
                                      daemon=True, name=f"modpilot-rollout-{w}")
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        self.local = _Shard(factory, shares[0])
        self._start(envs, workers)

    def _submit(self, w: int, method: str, *args):
        if w == 0:  # answered when asked for: after the remote shards have their requests
            return method, args
        try:
            self.remotes[w].send((method, args))
        except (BrokenPipeError, ConnectionResetError, EOFError):
            raise self._dead(w) from None
        return w

    def _answer(self, w: int, ticket):
        if w == 0:
            method, args = ticket
            return getattr(self.local, method)(*args)
        try:
            return self.remotes[w].recv()
        except (EOFError, ConnectionResetError, BrokenPipeError):
            raise self._dead(w) from None

    def _dead(self, w: int) -> RolloutWorkerDied:
        process = self.processes[w]
        process.join(timeout=1.0)
        return self._died(w, f"pid {process.pid}, exit code {process.exitcode}")

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            try:
                self.step_wait()
            except RolloutWorkerDied:
                pass
        self.local.close()
        for remote in self.remotes[1:]:
            try:
                remote.send(("close", ()))
            except (BrokenPipeError, ConnectionResetError, EOFError):
                pass
        for process in self.processes[1:]:
            process.join(timeout=5.0)
            if process.is_alive():
                process.terminate()
        self.closed = True


__all__ = ["BACKENDS", "BatchedSubprocVecEnv", "MAX_ENVS_PER_CORE", "RolloutWorkerDied", "ShardedVecEnv", "check_envs",
           "make_vec_env"]
