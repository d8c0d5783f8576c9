"""Engines: where one item's command runs (local subprocesses, Ray tasks, submitit jobs)."""

from __future__ import annotations

import os
import subprocess
import tempfile
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

from prefpipe.repro.proc import interrupt, resolve, worker_env

Engine = Literal["local", "ray", "slurm"]


class EngineMissing(RuntimeError):
    """The chosen engine's optional dependency is not installed."""


class Runner(Protocol):
    """Runs one item's command to completion, its output in ``log``; returns its exit code.
    ``cwd`` None: the command needs no particular directory (isolated workers). ``cancel`` stops
    all."""

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int: ...

    def cancel(self) -> None: ...


def make_runner(engine: Engine, address: str | None = None) -> Runner:
    """The runner for ``engine`` (``address``: a Ray cluster's).

    Raises:
        EngineMissing: the engine's optional dependency is not installed.
        ValueError: an unknown engine.
    """
    if engine == "local":
        return LocalRunner()
    if engine == "ray":
        return RayRunner(address)
    if engine == "slurm":
        return SlurmRunner()
    raise ValueError(f"--engine {engine!r}: must be local, ray or slurm")


@dataclass
class LocalRunner:
    """A subprocess per item (the pool of threads only waits on them)."""

    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)
    cancelled: bool = False

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int:
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "wb") as f:
            with self.lock:
                if self.cancelled:
                    return 130
                p = subprocess.Popen(
                    resolve(cmd),
                    cwd=cwd,
                    stdout=f,
                    stderr=subprocess.STDOUT,
                    env=worker_env(),
                    start_new_session=True,
                )
                self.procs[item] = p
            rc = p.wait()
        with self.lock:
            self.procs.pop(item, None)
        return rc

    def cancel(self) -> None:
        with self.lock:
            self.cancelled = True
            procs = list(self.procs.values())
        interrupt(procs)


def run_captured(cmd: list[str], cwd: str | None) -> tuple[int, bytes]:
    """Runs ``cmd`` where this function runs (a Ray or Slurm worker), with that worker's Python
    and environment; returns the exit code and the output, which the driver writes to the log
    (the driver's log folder need not exist on the worker)."""
    if cwd is not None and not os.path.isdir(cwd):
        msg = f"prefpipe: {cwd} does not exist on this worker; use --no-shared-fs\n"
        return 2, msg.encode()
    with tempfile.TemporaryFile() as f:
        p = subprocess.Popen(
            resolve(cmd), cwd=cwd, stdout=f, stderr=subprocess.STDOUT, env=worker_env(),
            start_new_session=True,
        )  # fmt: skip
        try:
            rc = p.wait()
        except BaseException:  # cancelled: stop dvc and the stage it runs, not just dvc
            interrupt([p])
            raise
        f.seek(0)
        return rc, f.read()


def _write_log(log: Path, out: bytes) -> None:
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_bytes(out)


class RayRunner:
    """One Ray task (1 CPU, retried once on a lost worker) per item; ``ray.init()`` starts a
    local instance, ``address`` or ``RAY_ADDRESS`` joins a cluster."""

    def __init__(self, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise EngineMissing(
                "engine 'ray' needs Ray: pip install 'prefpipe[ray]' (or pip install ray)"
            ) from None
        self.ray = ray
        if not ray.is_initialized():
            ray.init(
                address=address or os.environ.get("RAY_ADDRESS"),
                include_dashboard=False,
                log_to_driver=False,
            )
        self._remote = ray.remote(num_cpus=1, max_retries=1)(run_captured)
        self._refs: list[object] = []

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int:
        ref = self._remote.remote(cmd, str(cwd) if cwd else None)
        self._refs.append(ref)
        rc, out = self.ray.get(ref)
        _write_log(log, out)
        return int(rc)

    def cancel(self) -> None:
        for ref in self._refs:  # KeyboardInterrupt in the task: it stops its process group
            try:
                self.ray.cancel(ref)
            except Exception:  # already finished
                pass


class SlurmRunner:
    """submitit jobs (``slurm`` on a cluster; submitit's local executor elsewhere,
    ``cluster="local"``). Items that become ready together (all sweep items once their tasks'
    reward models exist) go in as one job array; an item's evaluation, ready later, in a later
    array. submitit's own folder must be shared with the nodes, as on any Slurm site; the repo
    need not be (``isolated``).

    Args:
        batch_seconds: how long a submission waits for others to join its array.
    """

    def __init__(
        self,
        folder: Path = Path(".prefpipe") / "submitit",
        cluster: str | None = None,
        batch_seconds: float = 1.0,
    ):
        try:
            import submitit
        except ImportError:
            raise EngineMissing(
                "engine 'slurm' needs submitit: pip install 'prefpipe[slurm]' (or submitit)"
            ) from None
        self.executor = submitit.AutoExecutor(folder=folder, cluster=cluster)
        self.executor.update_parameters(cpus_per_task=1, timeout_min=24 * 60)
        self.batch_seconds = batch_seconds
        self._jobs: list[Any] = []
        self._queue: list[tuple[list[str], str | None, Future[Any]]] = []
        self._lock = threading.Lock()
        self.arrays: list[int] = []
        """Size of every array submitted (for tests and logs)."""

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int:
        fut: Future[Any] = Future()
        with self._lock:
            self._queue.append((cmd, str(cwd) if cwd else None, fut))
            first = len(self._queue) == 1
        if first:  # this caller submits the array once the others had time to join
            time.sleep(self.batch_seconds)
            with self._lock:
                batch, self._queue = self._queue, []
            try:
                with self.executor.batch():
                    jobs = [self.executor.submit(run_captured, c, w) for c, w, _ in batch]
            except Exception as err:
                for *_, f in batch:
                    f.set_exception(err)
            else:
                self._jobs += jobs
                self.arrays.append(len(jobs))
                for job, (*_, f) in zip(jobs, batch, strict=True):
                    f.set_result(job)
        rc, out = fut.result().result()
        _write_log(log, out)
        return int(rc)

    def cancel(self) -> None:
        for job in self._jobs:
            try:
                job.cancel()
            except Exception:
                pass
