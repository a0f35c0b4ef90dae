"""Rollout workers as Ray actors: :class:`RayVecEnv` (``modpilot train --algo ppo --worker-backend ray``),
and joining a cluster (:func:`connect`, which the sweep's ``training.ray_backend`` uses too).

With ``training.ray_backend``, the only modules of modpilot that import Ray (``pip install
'modpilot[cluster]'``), and only when called.
"""
from __future__ import annotations

import os
from typing import Callable

import gymnasium as gym

from .vector import MAX_ENVS_PER_CORE, ShardedVecEnv, _Shard, _shares, check_envs


def connect(address: str | None = None, cpus: int | None = None) -> None:
    """Join the Ray cluster at ``address`` (``ray start --head`` printed it), or start a private one on this
    machine (``cpus`` CPUs, every server on 127.0.0.1, token auth, no dashboard); again is a no-op."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if not address:
        # Ray's "local only" switch: every Ray server of the private cluster binds 127.0.0.1
        # (without it the GCS and raylets listen on all interfaces), and token auth on.
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
        os.environ.setdefault("RAY_AUTH_MODE", "token")
    import ray

    if ray.is_initialized():
        return
    try:
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
        else:
            ray.init(num_cpus=cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False,
                     logging_level="WARNING", _node_ip_address="127.0.0.1")
    except BaseException:
        ray.shutdown()
        raise


def cluster_cpus() -> int:
    import ray

    return int(ray.cluster_resources().get("CPU", 1))


def ray_vec_env(factory: Callable[[int], gym.Env], envs: int, workers: int) -> "RayVecEnv":
    """``envs`` envs in ``workers`` Ray actors on the joined cluster (at most MAX_ENVS_PER_CORE envs per CPU of it)."""
    check_envs(envs, workers, cores=cluster_cpus())
    return RayVecEnv(factory, envs, workers)


class RayVecEnv(ShardedVecEnv):
    """N envs in W Ray actors (one CPU each) on the cluster ``ray.init`` joined: rollout workers beyond
    one machine (docs/cluster.md). The same shards as :class:`BatchedSubprocVecEnv`, so the same
    flights; a lost actor ends the step with :class:`RolloutWorkerDied`."""

    def __init__(self, factory: Callable[[int], gym.Env], envs: int, workers: int, cpus_per_worker: float = 1.0):
        import ray

        if not ray.is_initialized():
            raise RuntimeError("RayVecEnv: connect() to the cluster the rollout workers should run on first")
        self.ray = ray
        shard = ray.remote(num_cpus=cpus_per_worker, max_restarts=0)(_Shard)
        self.actors = [shard.options(name=None).remote(factory, indices) for indices in _shares(envs, workers)]
        self._start(envs, workers)

    def _submit(self, w: int, method: str, *args):
        return getattr(self.actors[w], method).remote(*args)

    def _answer(self, w: int, ticket):
        try:
            return self.ray.get(ticket)
        except self.ray.exceptions.RayActorError as exc:
            raise self._died(w, f"Ray actor {self.actors[w]._actor_id.hex()[:12]}: {type(exc).__name__}") from None

    def close(self) -> None:
        if self.closed:
            return
        for actor in self.actors:
            try:
                self.ray.get(actor.close.remote(), timeout=30)
            except Exception:  # already gone
                pass
            self.ray.kill(actor)
        self.closed = True


__all__ = ["MAX_ENVS_PER_CORE", "RayVecEnv", "cluster_cpus", "connect", "ray_vec_env"]
