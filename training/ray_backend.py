"""The Ray backend of ``training.sweep``: one Ray task per (experiment, seed) run.

With ``training.ray_workers`` (rollout workers as Ray actors), the only modules of modpilot that
import Ray (``pip install 'modpilot[cluster]'``).

* Without an address Ray starts a private cluster on the local machine: 127.0.0.1 only,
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
import signal
import tarfile
from pathlib import Path

from .experiments import run_dependencies, run_folder
from .ray_workers import connect
from .sweep import RunFailed, RunKey, RunSpec, execute, ignore_sigint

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
