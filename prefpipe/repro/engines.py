"""Engines: where one item's command runs (local subprocesses, Ray tasks, submitit jobs)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

from prefpipe.repro.proc import group_dies_with_me, interrupt, resolve, worker_env

Engine = Literal["local", "ray", "slurm"]


class EngineMissing(RuntimeError):
    """The chosen engine's optional dependency is not installed."""


class Runner(Protocol):
    """Runs one item's command to completion, its output in ``log``; returns its exit code.
    ``cwd`` None: the command needs no particular directory (isolated workers). ``cancel`` stops
    all."""

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int: ...

    def cancel(self) -> None: ...


def make_runner(
    engine: Engine, address: str | None = None, slurm: dict[str, Any] | None = None
) -> Runner:
    """The runner for ``engine`` (``address``: a Ray cluster's; ``slurm``: submitit's
    executor parameters, see :class:`SlurmRunner`).

    Raises:
        EngineMissing: the engine's optional dependency is not installed.
        ValueError: an unknown engine.
    """
    if engine == "local":
        return LocalRunner()
    if engine == "ray":
        return RayRunner(address)
    if engine == "slurm":
        return SlurmRunner(parameters=slurm)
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


def run_captured(cmd: list[str], cwd: str | None, live: str | None = None) -> tuple[int, bytes]:
    """Runs ``cmd`` where this function runs (a Ray or Slurm worker), with that worker's Python
    and environment; returns the exit code and the output, which the driver writes to the log
    (the driver's log folder need not exist on the worker). The output's first line says where
    it ran (:func:`where`).

    Args:
        live: a file (on a folder the driver reads) that holds the output while it runs, so that
            an item whose job is lost still has its log; default: a temporary file.

    The item's processes end with this one (:func:`~prefpipe.repro.proc.group_dies_with_me`).
    """
    header = f"prefpipe: ran on {where()}\n".encode()
    if cwd is not None and not os.path.isdir(cwd):
        msg = f"prefpipe: {cwd} does not exist on this worker; use --no-shared-fs\n"
        return 2, header + msg.encode()
    if live is not None:
        os.makedirs(os.path.dirname(live), exist_ok=True)
    with open(live, "w+b") if live else tempfile.TemporaryFile() as f:
        f.write(header)
        f.flush()
        p = subprocess.Popen(
            resolve(cmd), cwd=cwd, stdout=f, stderr=subprocess.STDOUT, env=worker_env(),
            start_new_session=True,
        )  # fmt: skip
        with group_dies_with_me(p.pid):
            try:
                rc = p.wait()
            except BaseException:  # cancelled: stop dvc and the stage it runs, not just dvc
                interrupt([p])
                raise
        if rc != 0:  # a signal leaves no message of its own
            why = f"killed by {signal.Signals(-rc).name}" if rc < 0 else f"exit status {rc}"
            f.write(f"\nprefpipe: the item's command ended: {why}\n".encode())
        f.seek(0)
        return rc, f.read()


def where() -> str:
    """This worker, as the item's log names it: the Slurm job and node, or the Ray node (an id:
    a cluster's nodes may share a host), and the host."""
    host = socket.gethostname()
    env = os.environ
    if "SLURM_JOB_ID" in env:
        job = env["SLURM_JOB_ID"]
        if "SLURM_ARRAY_JOB_ID" in env:
            job = f"{env['SLURM_ARRAY_JOB_ID']}_{env.get('SLURM_ARRAY_TASK_ID', '')}"
        return f"Slurm job {job}, node {env.get('SLURMD_NODENAME', '?')} ({host})"
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():
        return f"Ray node {ray.get_runtime_context().get_node_id()} ({host})"
    return host


def _write_log(log: Path, out: bytes) -> None:
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_bytes(out)


class RayRunner:
    """One Ray task (1 CPU) per item; ``ray.init()`` starts a local instance, ``address`` or
    ``RAY_ADDRESS`` joins a cluster. A task whose worker or node is lost runs once more,
    elsewhere; the lost attempt's processes end with its worker (:func:`run_captured`), and its
    outputs were not committed: DVC commits an item's outputs once its command exits 0."""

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
    need not be (``isolated``). An item's output is in ``folder``/live while it runs.

    A job that ends without a result (``scancel``, time limit, out of memory) is not run again:
    its item fails with its output so far and the job's state. (A job whose node fails is
    requeued by Slurm itself, where ``JobRequeue`` is on, its default.)

    Args:
        batch_seconds: how long a submission waits for others to join its array.
        parameters: submitit's executor parameters, over one CPU and 24 h per job
            (``slurm_partition``, ``timeout_min``, ``mem_gb``, ``slurm_array_parallelism``, ...).
    """

    def __init__(
        self,
        folder: Path = Path(".prefpipe") / "submitit",
        cluster: str | None = None,
        batch_seconds: float = 1.0,
        parameters: dict[str, Any] | None = None,
    ):
        try:
            import submitit
        except ImportError:
            raise EngineMissing(
                "engine 'slurm' needs submitit: pip install 'prefpipe[slurm]' (or submitit)"
            ) from None
        self.folder = Path(folder).resolve()  # the nodes' working directory may be another
        self.executor = submitit.AutoExecutor(folder=self.folder, cluster=cluster)
        self.executor.update_parameters(
            **{"cpus_per_task": 1, "timeout_min": 24 * 60, **(parameters or {})}
        )
        self.batch_seconds = batch_seconds
        self._jobs: list[Any] = []
        self._queue: list[tuple[list[str], str | None, str, Future[Any]]] = []
        self._lock = threading.Lock()
        self.arrays: list[int] = []
        """Size of every array submitted (for tests and logs)."""

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int:
        fut: Future[Any] = Future()
        live = str(self.folder / "live" / log.name)
        with self._lock:
            self._queue.append((cmd, str(cwd) if cwd else None, live, fut))
            first = len(self._queue) == 1
        if first:  # this caller submits the array once the others had time to join
            time.sleep(self.batch_seconds)
            with self._lock:
                batch, self._queue = self._queue, []
            try:
                with self.executor.batch():
                    jobs = [self.executor.submit(run_captured, *c) for *c, _ in batch]
            except Exception as err:
                for *_, f in batch:
                    f.set_exception(err)
            else:
                self._jobs += jobs
                self.arrays.append(len(jobs))
                for job, (*_, f) in zip(jobs, batch, strict=True):
                    f.set_result(job)
        job = fut.result()
        _write_log(log, f"prefpipe: Slurm job {job.job_id} (submitted)\n".encode())
        try:
            rc, out = job.result()
        except Exception:  # no result: cancelled, killed, timed out
            _write_log(log, _lost_job_log(job, Path(live)))
            raise
        _write_log(log, out)
        return int(rc)

    def cancel(self) -> None:
        for job in self._jobs:
            try:
                job.cancel()
            except Exception:
                pass


def _lost_job_log(job: Any, live: Path) -> bytes:
    """What the driver knows of a job that ended without a result: its state (sacct), the
    item's output so far, the tail of the job's own error stream (submitit's)."""
    try:
        state = job.get_info(mode="force").get("State", "UNKNOWN")
    except Exception:
        state = "UNKNOWN"
    out = live.read_bytes() if live.exists() else b"(no output)\n"
    err = (job.stderr() or "").splitlines()[-10:]
    return (
        out
        + f"\nprefpipe: Slurm job {job.job_id} ended {state} without a result; "
        "its stderr ends:\n".encode()
        + "\n".join(err).encode()
        + b"\n"
    )
