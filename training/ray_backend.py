"""Ray: the backend of ``training.sweep`` (one Ray task per (experiment, seed) run), and rollout workers
as Ray actors (:class:`RayVecEnv`, ``modpilot train --algo ppo --worker-backend ray``).

The only module of modpilot that imports Ray (``pip install 'modpilot[cluster]'``).

* Without an address Ray starts a private local cluster on this machine: 127.0.0.1 only,
  no dashboard, usage statistics off, ``workers`` CPUs. With ``address`` (``ray start
  --head`` printed it, e.g. ``10.0.0.5:6379``) the sweep joins that cluster.
* Each task asks for ``cpus_per_run`` CPUs (one torch thread per run by default) and is
  retried by Ray when its worker dies (``max_retries``); a retried training resumes from
  the checkpoint in its run folder when it lands on the same node.
* Artefacts travel with the tasks, so nodes need no shared file system: a run receives the
  modules it depends on (as archives) and returns its run folder (without checkpoints,
  replay buffers and TensorBoard logs), which the driver unpacks into the output folder.
"""
from __future__ import annotations

import io
import os
import signal
import tarfile
from pathlib import Path

from typing import Callable

import gymnasium as gym

from .experiments import run_dependencies, run_folder
from .sweep import RunFailed, RunKey, RunSpec, execute, ignore_sigint
from .vector import ShardedVecEnv, _Shard, _shares

LEFT_BEHIND = ("checkpoint", "tb")  # stay on the worker's disk


def _pack(folder: Path, root: Path) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for path in sorted(folder.rglob("*")):
            rel = path.relative_to(root)
            if path.is_file() and not any(part in LEFT_BEHIND for part in path.relative_to(folder).parts):
                tar.add(path, arcname=str(rel))
    return buf.getvalue()


def _unpack(data: bytes, root: Path) -> None:
    root.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        tar.extractall(root, filter="data")


def _task(spec: RunSpec, deps: dict[str, bytes]) -> tuple[dict, bytes]:
    """In a Ray worker: put the dependencies' modules in place, run, return the run folder."""
    out = Path(spec.out)
    for archive in deps.values():
        _unpack(archive, out)
    result = execute(spec)
    return result, _pack(run_folder(out, spec.id, spec.seed), out)


class RayBackend:
    name = "ray"

    def __init__(self, address: str | None = None, workers: int = 2, cpus_per_run: float = 1.0, retries: int = 3,
                 log=print):
        connect(address, cpus=workers)  # a private loopback cluster without an address
        import ray

        self.ray = ray
        self.log = log
        total = ray.cluster_resources().get("CPU", workers)
        self.slots = max(1, int(total // cpus_per_run)) if address else workers
        self.remote = ray.remote(num_cpus=cpus_per_run, max_retries=retries)(_task)
        self.refs: dict = {}  # object ref -> (key, spec)

    @property
    def free(self) -> int:
        return self.slots - len(self.refs)

    def submit(self, spec: RunSpec) -> None:
        out = Path(spec.out)
        deps = {}
        for dep in run_dependencies(spec.id, spec.plan):
            module = run_folder(out, dep, spec.seed) / "run" / "module"
            if module.is_dir():
                deps[dep] = _pack(module, out)
        ref = self.remote.remote(spec, deps)
        self.refs[ref] = (spec.key, spec)

    def wait(self, timeout_s: float = 0.5) -> list[tuple[RunKey, dict]]:
        if not self.refs:
            return []
        ready, _ = self.ray.wait(list(self.refs), num_returns=1, timeout=timeout_s)
        finished = []
        for ref in ready:
            key, spec = self.refs.pop(ref)
            try:
                result, archive = self.ray.get(ref)
            except Exception as exc:  # the task's error, or its worker died more often than it may
                raise RunFailed(f"run {key} failed on Ray: {type(exc).__name__}: {exc}") from exc
            _unpack(archive, Path(spec.out))
            finished.append((key, result))
        return finished

    def shutdown(self) -> None:
        """Cancel the tasks still running (their workers are killed) and leave the cluster; a private
        one stops. A second Ctrl-C meanwhile cannot leave a task behind."""
        previous = ignore_sigint()
        try:
            for ref in list(self.refs):
                self.ray.cancel(ref, force=True)
            self.refs.clear()
            self.ray.shutdown()
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)


# --------------------------------------------------------------------------- rollout workers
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
