"""Run the pipeline's matrix items side by side, on local cores or a cluster, through DVC.

DVC runs stages one at a time, but releases its repo lock while a stage's command runs, so
several ``dvc --wait-for-lock repro --single-item <item>`` processes can share one workspace,
each recording its own item in dvc.lock and the run-cache. This module only schedules:

1. ``dvc repro`` of everything upstream of the matrix stages (plain, sequential);
2. the matrix items that ``dvc status`` reports stale, each as its own
   ``dvc --wait-for-lock repro --single-item`` process, an item starting once the items it
   depends on (an ``evaluate`` item on its ``sweep`` item) have succeeded;
3. a plain ``dvc repro`` for the stages that aggregate them (the report).

DVC still decides what is stale and records every result; nothing is run by hand and
committed. An item that fails does not stop the others (its dependents are skipped); Ctrl-C
stops every worker, and the stages' atomic writes leave no half-written output that looks whole.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Protocol

import yaml

Engine = Literal["local", "ray", "slurm"]
LOG_DIR = Path(".prefpipe") / "logs"


class EngineMissing(RuntimeError):
    """The chosen engine's optional dependency is not installed."""


@dataclass(frozen=True)
class Plan:
    """What a parallel repro will do."""

    upstream: tuple[str, ...]
    """Stage items upstream of the matrix, brought up to date first with plain dvc repro."""
    items: dict[str, tuple[str, ...]]
    """Stale matrix items, each with the matrix items it waits for."""
    matrix_all: tuple[str, ...]
    """All matrix items (stale or not)."""


def _matrix_stage_names(root: Path) -> set[str]:
    spec = yaml.safe_load((root / "dvc.yaml").read_text())
    return {name for name, st in (spec.get("stages") or {}).items() if "matrix" in st}


def plan(root: Path, targets: Sequence[str] = (), force: bool = False) -> Plan:
    """Reads the DVC graph and status.

    Args:
        targets: restrict to these matrix items or stage names (all matrix items by default).
        force: treat every selected matrix item as stale.
    """
    from dvc.repo import Repo

    matrix = _matrix_stage_names(root)
    with Repo(str(root)) as repo:
        graph = repo.index.graph
        names = {s: s.addressing for s in graph.nodes}
        items = [s for s in graph.nodes if s.name.split("@")[0] in matrix]
        if targets:
            items = [s for s in items if names[s] in targets or s.name.split("@")[0] in targets]
        item_set = set(items)
        upstream: set[str] = set()
        deps: dict[str, tuple[str, ...]] = {}
        import networkx as nx

        for s in items:
            below = nx.descendants(graph, s)  # edges point from a stage to its dependencies
            upstream |= {names[d] for d in below if d not in item_set}
            deps[names[s]] = tuple(sorted(names[d] for d in below if d in item_set))
    stale = set(deps) if force else _stale(root, list(deps))
    # An item downstream of a stale one will be stale once that one runs, though status cannot
    # say so yet (its inputs are still the old ones).
    grew = True
    while grew:
        grew = False
        for k, v in deps.items():
            if k not in stale and any(d in stale for d in v):
                stale.add(k)
                grew = True
    return Plan(
        upstream=tuple(sorted(upstream)),
        items={k: tuple(d for d in v if d in stale) for k, v in deps.items() if k in stale},
        matrix_all=tuple(sorted(deps)),
    )


def _stale(root: Path, items: list[str]) -> set[str]:
    if not items:
        return set()
    out = _dvc(["status", "--json", *items], root, capture=True)
    changed = json.loads(out or "{}")
    stale = {k.split(":")[-1] for k in changed}
    return {i for i in items if i in stale}


def _dvc(args: list[str], cwd: Path, capture: bool = False) -> str:
    cmd = [sys.executable, "-m", "dvc", *args]
    res = subprocess.run(cmd, cwd=cwd, capture_output=capture, text=True, env=worker_env())
    if res.returncode != 0:
        tail = (res.stderr or "")[-2000:] if capture else ""
        raise subprocess.CalledProcessError(res.returncode, cmd, res.stdout, tail)
    return res.stdout if capture else ""


def worker_env() -> dict[str, str]:
    """Environment of every worker: single-threaded BLAS/OpenMP (torch is set to one thread in
    the stages too), the venv's bin first on PATH."""
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    bindir = str(Path(sys.executable).parent)
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"
    return env


def item_command(item: str, force: bool = False) -> list[str]:
    force_flag = ["--force"] if force else []
    return [
        sys.executable,
        "-m",
        "dvc",
        "--wait-for-lock",
        "repro",
        "--single-item",
        *force_flag,
        item,
    ]


# --- engines ------------------------------------------------------------------------------


class Runner(Protocol):
    """Runs one item's command to completion; returns its exit code. ``cancel`` stops all."""

    def run(self, item: str, cmd: list[str], cwd: Path, log: Path) -> int: ...

    def cancel(self) -> None: ...


@dataclass
class LocalRunner:
    """A subprocess per item (the pool of threads only waits on them)."""

    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)
    cancelled: bool = False

    def run(self, item: str, cmd: list[str], cwd: Path, log: Path) -> int:
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "wb") as f:
            with self.lock:
                if self.cancelled:
                    return 130
                p = subprocess.Popen(
                    cmd,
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
        for p in procs:  # SIGINT first: dvc then stops its stage cleanly
            _signal_group(p, signal.SIGINT)
        deadline = time.monotonic() + 20
        for p in procs:
            try:
                p.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                _signal_group(p, signal.SIGKILL)


def _signal_group(p: subprocess.Popen[bytes], sig: int) -> None:
    try:
        os.killpg(p.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


class RayRunner:
    """One Ray task (1 CPU, retried once on a lost worker) per item; ``ray.init()`` starts a
    local instance, ``address`` or ``RAY_ADDRESS`` joins a cluster sharing this filesystem."""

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

        @ray.remote(num_cpus=1, max_retries=1)
        def _run(cmd: list[str], cwd: str, log: str, env: dict[str, str]) -> int:
            Path(log).parent.mkdir(parents=True, exist_ok=True)
            with open(log, "wb") as f:
                return subprocess.run(
                    cmd, cwd=cwd, stdout=f, stderr=subprocess.STDOUT, env=env
                ).returncode

        self._remote = _run
        self._refs: list[object] = []

    def run(self, item: str, cmd: list[str], cwd: Path, log: Path) -> int:
        ref = self._remote.remote(cmd, str(cwd), str(log), worker_env())
        self._refs.append(ref)
        return int(self.ray.get(ref))

    def cancel(self) -> None:
        for ref in self._refs:
            try:
                self.ray.cancel(ref, force=True)
            except Exception:  # already finished
                pass


class SlurmRunner:
    """One submitit job per item (``slurm`` on a cluster; submitit's local executor elsewhere)."""

    def __init__(self, folder: Path = Path(".prefpipe") / "submitit", cluster: str | None = None):
        try:
            import submitit
        except ImportError:
            raise EngineMissing(
                "engine 'slurm' needs submitit: pip install 'prefpipe[slurm]' (or submitit)"
            ) from None
        self.executor = submitit.AutoExecutor(folder=folder, cluster=cluster)
        self.executor.update_parameters(cpus_per_task=1, timeout_min=24 * 60)
        self._jobs: list[object] = []

    def run(self, item: str, cmd: list[str], cwd: Path, log: Path) -> int:
        job = self.executor.submit(_run_logged, cmd, str(cwd), str(log), worker_env())
        self._jobs.append(job)
        return int(job.result())

    def cancel(self) -> None:
        for job in self._jobs:
            try:
                job.cancel()  # type: ignore[attr-defined]
            except Exception:
                pass


def _run_logged(cmd: list[str], cwd: str, log: str, env: dict[str, str]) -> int:
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    with open(log, "wb") as f:
        return subprocess.run(cmd, cwd=cwd, stdout=f, stderr=subprocess.STDOUT, env=env).returncode


def make_runner(engine: Engine, address: str | None = None) -> Runner:
    if engine == "local":
        return LocalRunner()
    if engine == "ray":
        return RayRunner(address)
    if engine == "slurm":
        return SlurmRunner()
    raise ValueError(f"--engine {engine!r}: must be local, ray or slurm")


# --- scheduling ---------------------------------------------------------------------------


@dataclass
class Outcome:
    done: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    """item -> tail of its log"""
    skipped: list[str] = field(default_factory=list)
    cached: list[str] = field(default_factory=list)


def run_items(
    items: dict[str, tuple[str, ...]],
    runner: Runner,
    jobs: int,
    cwd: Path,
    say: Callable[[str], None] = print,
    cmd_for: Callable[[str], list[str]] = item_command,
) -> Outcome:
    """Runs every item once its dependencies succeeded, at most ``jobs`` at a time."""
    out = Outcome()
    pending = dict(items)
    running: dict[Future[int], str] = {}
    total = len(items)

    def status(item: str, state: str) -> None:
        n = len(out.done) + len(out.failed) + len(out.skipped)
        say(f"[{n}/{total}] {state:<8} {item}")

    with ThreadPoolExecutor(max_workers=max(jobs, 1)) as pool:
        try:
            for item in pending:
                status(item, "queued")
            while pending or running:
                ready = [
                    i
                    for i, d in pending.items()
                    if all(x in out.done for x in d) and len(running) < jobs
                ]
                for item in ready[: max(jobs - len(running), 0)]:
                    del pending[item]
                    log = cwd / LOG_DIR / f"{item.replace('/', '_')}.log"
                    running[pool.submit(runner.run, item, cmd_for(item), cwd, log)] = item
                    status(item, "running")
                for item in [
                    i
                    for i, d in pending.items()
                    if any(x in out.failed or x in out.skipped for x in d)
                ]:
                    del pending[item]
                    out.skipped.append(item)
                    status(item, "skipped")
                if not running:
                    if pending:  # dependencies outside the stale set; nothing can start
                        for item in list(pending):
                            out.skipped.append(item)
                            del pending[item]
                    break
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in finished:
                    item = running.pop(fut)
                    log = cwd / LOG_DIR / f"{item.replace('/', '_')}.log"
                    rc = fut.result()
                    text = log.read_text(errors="replace") if log.exists() else ""
                    if rc == 0:
                        out.done.append(item)
                        if "Running stage" not in text:
                            out.cached.append(item)
                        status(item, "cached" if item in out.cached else "done")
                    else:
                        out.failed[item] = "\n".join(text.splitlines()[-15:])
                        status(item, "failed")
        except KeyboardInterrupt:
            say("interrupted: stopping all workers")
            runner.cancel()
            raise
    return out


def parallel_repro(
    root: Path,
    jobs: int | None = None,
    engine: Engine = "local",
    targets: Iterable[str] = (),
    address: str | None = None,
    say: Callable[[str], None] = print,
    force: bool = False,
) -> Outcome:
    """The whole ``prefpipe repro``: upstream, matrix items on the engine, then the rest.

    With ``force``, the selected matrix items run even if up to date (upstream stages do not).
    """
    jobs = jobs or os.cpu_count() or 1
    runner = make_runner(engine, address)  # fail on a missing engine before any work
    first = plan(root, tuple(targets))
    if first.upstream:
        say(f"upstream: dvc repro {' '.join(first.upstream)}")
        _dvc(["repro", *first.upstream], root)
    p = plan(root, tuple(targets), force=force)
    say(f"{len(p.items)} of {len(p.matrix_all)} matrix items to run, {jobs} at a time on {engine}")
    out = run_items(
        p.items, runner, jobs, root, say, cmd_for=lambda item: item_command(item, force)
    )
    if out.failed:
        return out
    say("aggregating: dvc repro")
    _dvc(["repro"] if not targets else ["repro", *targets], root)
    return out
