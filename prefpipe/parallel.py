"""Run the pipeline's matrix items side by side, on local cores or a cluster, through DVC.

DVC runs stages one at a time, but releases its repo lock while a stage's command runs, so
several ``dvc --wait-for-lock repro --single-item <item>`` processes can share one workspace,
each recording its own item in dvc.lock and the run-cache. This module only schedules:

1. the stale matrix items and the stale stage items upstream of them (``dvc status`` decides),
   each as its own ``dvc --wait-for-lock repro --single-item`` process, an item starting once
   the items it depends on have succeeded (a task's ``sweep`` items after its ``fit_reward``,
   an ``evaluate`` item after its ``sweep`` item; two tasks' baselines train side by side);
2. a plain ``dvc repro`` for the stages that aggregate them (the report).

DVC still decides what is stale and records every result; nothing is run by hand and
committed. An item that fails does not stop the others (its dependents are skipped); Ctrl-C
stops every worker, and the stages' atomic writes leave no half-written output that looks whole.

Without a shared filesystem (``isolated``), the driver pushes the upstream outputs and its
run-cache to the DVC remote; each worker clones the pushed commit, restores the item's ancestors
from the run-cache (``dvc repro --pull``), runs the item and pushes its run-cache
(``dvc push --run-cache``); the driver then restores every item from the run-cache
(``dvc repro --pull --single-item``), which records it in dvc.lock without running it again.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import yaml

Engine = Literal["local", "ray", "slurm"]
LOG_DIR = Path(".prefpipe") / "logs"
PYTHON = "{python}"
"""Stands for the interpreter in a worker's command; each worker puts its own there (a cluster
node's Python need not live where the driver's does)."""


class EngineMissing(RuntimeError):
    """The chosen engine's optional dependency is not installed."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_items`; ``outcome`` holds the items that had finished."""

    def __init__(self, outcome: Outcome):
        super().__init__()
        self.outcome = outcome


class IsolatedModeError(RuntimeError):
    """The repo is not in a state that workers without a shared filesystem can reproduce."""


@dataclass(frozen=True)
class Plan:
    """What a parallel repro will do."""

    upstream: tuple[str, ...]
    """Stage items upstream of the matrix, brought up to date first with plain dvc repro."""
    items: dict[str, tuple[str, ...]]
    """Stale matrix items, each with the matrix items it waits for."""
    matrix_all: tuple[str, ...]
    """All matrix items (stale or not)."""
    needs: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """Every stage item each stale item needs (upstream and matrix), for isolated workers."""
    sources: tuple[str, ...] = ()
    """Paths the selected stages read that no stage writes (code, params files, dvc.yaml)."""


def _matrix_stage_names(root: Path) -> set[str]:
    spec = yaml.safe_load((root / "dvc.yaml").read_text())
    return {name for name, st in (spec.get("stages") or {}).items() if "matrix" in st}


def plan(
    root: Path, targets: Sequence[str] = (), force: bool = False, with_upstream: bool = False
) -> Plan:
    """Reads the DVC graph and status.

    Args:
        targets: restrict to these matrix items or stage names (all matrix items by default).
        force: treat every selected matrix item as stale (upstream stages are never forced).
        with_upstream: schedule the stage items upstream of the matrix too (the baselines of
            several tasks then train side by side); ``upstream`` is then empty.
    """
    import networkx as nx
    from dvc.repo import Repo

    matrix = _matrix_stage_names(root)
    with Repo(str(root)) as repo:
        graph = repo.index.graph  # edges point from a stage to its dependencies
        names = {s: _address(s, root) for s in graph.nodes}
        items = [s for s in graph.nodes if s.name.split("@")[0] in matrix]
        if targets:
            items = [s for s in items if names[s] in targets or s.name.split("@")[0] in targets]
        below = {s: nx.descendants(graph, s) for s in items}
        selected = set(items).union(*below.values())
        sched = selected if with_upstream else set(items)
        deps = {
            names[s]: tuple(sorted(names[d] for d in nx.descendants(graph, s) if d in sched))
            for s in sched
        }
        upstream = {names[d] for d in selected - sched}
        needs = {names[s]: tuple(sorted(names[d] for d in below[s])) for s in items}
        written = {str(o.def_path) for st in graph.nodes for o in st.outs}
        sources = {"dvc.yaml"} | {
            str(d.def_path) for st in selected for d in st.deps if str(d.def_path) not in written
        }
    matrix_names = set(needs)
    if force:
        stale = matrix_names | _stale(root, [d for d in deps if d not in matrix_names])
    else:
        stale = _stale(root, list(deps))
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
        matrix_all=tuple(sorted(matrix_names)),
        needs={k: v for k, v in needs.items() if k in stale},
        sources=tuple(sorted(sources)),
    )


def _address(stage: Any, root: Path) -> str:
    """The stage's name as DVC's command line in ``root`` spells it (dvc's own ``addressing``
    is relative to the current directory)."""
    rel = os.path.relpath(stage.path, root)
    return stage.name if rel == "dvc.yaml" else f"{rel}:{stage.name}"


def _stale(root: Path, items: list[str]) -> set[str]:
    if not items:
        return set()
    out = _dvc(["status", "--json", *items], root, capture=True)
    changed = json.loads(out or "{}")
    stale = {k.split(":")[-1] for k in changed}
    return {i for i in items if i in stale}


def _dvc(
    args: list[str], cwd: Path, capture: bool = False, env: dict[str, str] | None = None
) -> str:
    cmd = [sys.executable, "-m", "dvc", *args]
    res = subprocess.run(cmd, cwd=cwd, capture_output=capture, text=True, env=env or worker_env())
    if res.returncode != 0:
        tail = (res.stderr or res.stdout or "")[-2000:] if capture else ""
        raise subprocess.CalledProcessError(res.returncode, cmd, res.stdout, tail)
    return res.stdout if capture else ""


def _git(args: list[str], cwd: Path) -> str:
    res = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if res.returncode != 0:
        raise subprocess.CalledProcessError(res.returncode, ["git", *args], res.stdout, res.stderr)
    return res.stdout


def worker_env() -> dict[str, str]:
    """Environment of every worker: single-threaded BLAS/OpenMP (torch is set to one thread in
    the stages too), the venv's bin first on PATH."""
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    bindir = str(Path(sys.executable).parent)
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"
    return env


def resolve(cmd: Sequence[str]) -> list[str]:
    """The command with this process's interpreter in place of ``PYTHON``."""
    return [sys.executable if c == PYTHON else c for c in cmd]


def item_command(item: str, force: bool = False) -> list[str]:
    force_flag = ["--force"] if force else []
    return [
        PYTHON,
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
    """Runs one item's command to completion, its output in ``log``; returns its exit code.
    ``cwd`` None: the command needs no particular directory (isolated workers). ``cancel`` stops
    all."""

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int: ...

    def cancel(self) -> None: ...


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
            _signal_group(p, signal.SIGINT)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                _signal_group(p, signal.SIGKILL)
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
    restored: list[str] = field(default_factory=list)
    """isolated: items the driver checked out from the run-cache the workers pushed"""
    reran: list[str] = field(default_factory=list)
    """isolated: items the driver found no run-cache entry for, so DVC ran them here"""


def run_items(
    items: dict[str, tuple[str, ...]],
    runner: Runner,
    jobs: int,
    cwd: Path,
    say: Callable[[str], None] = print,
    cmd_for: Callable[[str], list[str]] = item_command,
    shared_fs: bool = True,
) -> Outcome:
    """Runs every item once its dependencies succeeded, at most ``jobs`` at a time; logs go to
    ``cwd``/.prefpipe/logs, and commands run in ``cwd`` unless not ``shared_fs``."""
    out = Outcome()
    # Items that more items wait for start first (a baseline before a sweep before its
    # evaluation), then by name: a fixed order, and the long chains are not left for last.
    below: dict[str, set[str]] = {i: set() for i in items}
    for i in items:
        stack = list(items[i])
        while stack:
            d = stack.pop()
            if d in below and i not in below[d]:
                below[d].add(i)
                stack.extend(items.get(d, ()))
    pending = {i: items[i] for i in sorted(items, key=lambda i: (-len(below[i]), i))}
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
                    where = cwd if shared_fs else None
                    running[pool.submit(runner.run, item, cmd_for(item), where, log)] = item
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
                    try:
                        rc = fut.result()
                    except Exception as err:  # the engine lost it: Ray task, Slurm job
                        rc = 1
                        log.parent.mkdir(parents=True, exist_ok=True)
                        with open(log, "a") as f:
                            f.write(f"\nprefpipe: the engine lost this item: {err!r}\n")
                    text = log.read_text(errors="replace") if log.exists() else ""
                    if rc == 0:
                        out.done.append(item)
                        if f"Running stage '{item}'" not in text:
                            out.cached.append(item)
                        status(item, "cached" if item in out.cached else "done")
                    else:
                        out.failed[item] = "\n".join(text.splitlines()[-15:])
                        status(item, "failed")
        except KeyboardInterrupt:
            say("interrupted: stopping all workers")
            runner.cancel()
            raise Interrupted(out) from None
    return out


# --- no shared filesystem -------------------------------------------------------------------


@dataclass(frozen=True)
class Isolated:
    """Where workers without the driver's filesystem get the code and the data."""

    git_url: str
    """A clone of this must hold ``rev`` (the driver's HEAD, pushed)."""
    rev: str
    remote_name: str
    remote_url: str
    """The driver's default DVC remote; every worker pulls from and pushes to it."""
    workdir: str | None = None
    """Where a worker makes its clone (on the worker); default: its temporary directory."""


def isolated_setup(root: Path, p: Plan, git_url: str | None, workdir: str | None) -> Isolated:
    """Checks that workers cloning the pushed commit would compute what this workspace would.

    Raises:
        IsolatedModeError: naming what to do (commit, push, add a DVC remote).
    """
    try:
        rev = _git(["rev-parse", "HEAD"], root).strip()
    except subprocess.CalledProcessError:
        raise IsolatedModeError(f"{root} has no git commit: commit and push it first") from None
    if git_url is None:
        try:
            git_url = _git(["remote", "get-url", "origin"], root).strip()
        except subprocess.CalledProcessError:
            raise IsolatedModeError(
                "no git remote 'origin': pass --git-url, the repo the workers clone"
            ) from None
    if (
        "://" not in git_url
        and ":" not in git_url.split("/")[0]
        and not Path(git_url).is_absolute()
    ):
        git_url = str((root / git_url).resolve())  # a local path: workers clone elsewhere
    dirty = _dirty_sources(root, (*p.sources, "stages", "prefpipe", "pyproject.toml"))
    if dirty:
        shown = ", ".join(dirty[:5]) + (" ..." if len(dirty) > 5 else "")
        raise IsolatedModeError(
            f"uncommitted changes the stages depend on: {shown}. The workers run the pushed "
            "commit, so commit and push these first."
        )
    if not _on_remote(root, git_url, rev):
        raise IsolatedModeError(
            f"HEAD {rev[:10]} is not on {git_url}: git push it first (the workers clone it)"
        )
    from dvc.repo import Repo

    with Repo(str(root)) as repo:
        conf = repo.config
        name = conf["core"].get("remote")
        if not name:
            raise IsolatedModeError(
                "no default DVC remote: dvc remote add -d NAME URL (workers pull and push there)"
            )
        url = str(conf["remote"][name]["url"])  # dvc resolves a relative path already
    return Isolated(git_url, rev, name, url, workdir)


def _dirty_sources(root: Path, sources: Sequence[str]) -> list[str]:
    prefix = _git(["rev-parse", "--show-prefix"], root).strip()  # the DVC repo may be a subdir
    fields = _git(["status", "--porcelain=v1", "-z", "--untracked-files=all"], root).split("\0")
    paths = []
    i = 0
    while i < len(fields):
        entry = fields[i]
        i += 1
        if not entry:
            continue
        paths.append(entry[3:])
        if entry[0] in "RC":  # a rename or copy: its source path is the next field
            paths.append(fields[i])
            i += 1
    dirty = []
    for path in paths:
        if not path.startswith(prefix):
            continue
        rel = path[len(prefix) :]
        if any(rel == s or rel.startswith(s.rstrip("/") + "/") for s in sources):
            dirty.append(rel)
    return dirty


def _on_remote(root: Path, git_url: str, rev: str) -> bool:
    try:
        refs = _git(["ls-remote", "--heads", "--tags", git_url], root).split()[::2]
    except subprocess.CalledProcessError as err:
        raise IsolatedModeError(f"git ls-remote {git_url} failed: {err.stderr.strip()}") from None
    for sha in set(refs):
        if sha == rev:
            return True
        ok = subprocess.run(
            ["git", "merge-base", "--is-ancestor", rev, sha], cwd=root, capture_output=True
        )
        if ok.returncode == 0:
            return True
    return False


def isolated_command(item: str, needs: Sequence[str], iso: Isolated, force: bool) -> list[str]:
    """``prefpipe repro-item``: what a worker runs for one item (see :func:`run_in_clone`)."""
    cmd = [PYTHON, "-m", "stages.cli", "repro-item", item, "--git-url", iso.git_url]
    cmd += ["--rev", iso.rev, "--remote-name", iso.remote_name, "--remote-url", iso.remote_url]
    cmd += [f"--needs={n}" for n in needs]
    if iso.workdir:
        cmd += ["--workdir", iso.workdir]
    return cmd + (["--force"] if force else [])


def run_in_clone(
    item: str,
    needs: Sequence[str],
    iso: Isolated,
    force: bool = False,
    say: Callable[[str], None] = print,
) -> None:
    """One isolated worker: clone ``iso.rev``, restore what ``item`` needs from the DVC
    run-cache, run ``item``, push its outputs and run-cache. The clone is removed if all went
    well, kept (and named) if not.

    Raises:
        subprocess.CalledProcessError: a step failed (its output is already on stdout).
    """
    base = Path(iso.workdir or tempfile.gettempdir()) / "prefpipe-work"
    base.mkdir(parents=True, exist_ok=True)
    clone = Path(tempfile.mkdtemp(prefix=item.replace("/", "_").replace("@", "_") + "-", dir=base))
    env = worker_env()
    # Stage commands import prefpipe/stages from the clone, not from wherever it is installed.
    env["PYTHONPATH"] = f"{clone}{os.pathsep}{env.get('PYTHONPATH', '')}".rstrip(os.pathsep)

    def step(cmd: list[str], cwd: Path) -> None:
        say(f"$ {' '.join(cmd)}")
        sys.stdout.flush()
        subprocess.run(cmd, cwd=cwd, env=env, check=True)

    dvc = [sys.executable, "-m", "dvc"]
    try:
        step(["git", "clone", "--quiet", "--no-checkout", iso.git_url, str(clone)], base)
        step(["git", "checkout", "--quiet", "--detach", iso.rev], clone)
        step([*dvc, "remote", "add", "--local", "--force", "--default", iso.remote_name,
              iso.remote_url], clone)  # fmt: skip
        say("$ (fetch the run-cache and its cache: false outputs)")
        pull_run_cache(clone, iso.remote_name)
        if needs:  # restored from the run-cache, not run again
            step([*dvc, "repro", "--pull", *needs], clone)
        force_flag = ["--force"] if force else []
        step([*dvc, "repro", "--pull", "--single-item", *force_flag, item], clone)
        say("$ (push the outputs, the run-cache and its cache: false outputs)")
        push_run_cache(clone, iso.remote_name, [item])
    except subprocess.CalledProcessError:
        say(f"{item}: failed; its clone is kept at {clone}")
        raise
    shutil.rmtree(clone, ignore_errors=True)


def restore_items(
    root: Path, items: Sequence[str], remote: str, order: dict[str, tuple[str, ...]]
) -> tuple[list[str], list[str], dict[str, str]]:
    """Checks the items out from the run-cache the workers pushed and records them in dvc.lock.

    Args:
        order: every item's ancestors; an item is restored after them (DVC runs
            ``--single-item`` targets in the order given).

    Returns:
        (restored, ran, lost): items restored; items DVC had to run here because the run-cache
        held no result for them (a worker computed something else: check the logs); items
        still not up to date, with DVC's output.
    """
    if not items:
        return [], [], {}
    pull_run_cache(root, remote)
    ordered = sorted(items, key=lambda i: (len(order.get(i, ())), i))
    cmd = [sys.executable, "-m", "dvc", "repro", "--pull", "--single-item", *ordered]
    res = subprocess.run(cmd, cwd=root, capture_output=True, text=True, env=worker_env())
    text = res.stdout + res.stderr
    ran = [i for i in ordered if f"Running stage '{i}'" in text]
    stale = _stale(root, list(ordered))
    tail = "\n".join(text.splitlines()[-15:])
    lost = {i: f"not restored from the run-cache:\n{tail}" for i in ordered if i in stale}
    restored = [i for i in ordered if i not in ran and i not in lost]
    return restored, [i for i in ran if i not in lost], lost


# DVC's ``push --run-cache`` sends the run entries and the targets' cached outputs, but not the
# ``cache: false`` outputs (metrics, plots) an entry records, although ``dvc repro`` commits them
# to the cache for that entry; without them a clone cannot restore the stage and runs it again.
# These two helpers move those objects too.


def push_run_cache(root: Path, remote: str, targets: Sequence[str]) -> None:
    """``dvc push --run-cache targets`` plus the cache: false outputs of every run entry."""
    _dvc(["push", "--run-cache", "-r", remote, *targets], root, capture=True)
    from dvc.repo import Repo

    with Repo(str(root)) as repo:
        objs = _uncached_objects(repo)
        if objs:
            repo.cloud.push(objs, remote=remote)


def pull_run_cache(root: Path, remote: str) -> None:
    """Fetches the remote's run entries and the cache: false outputs they record (the cached
    outputs come with ``dvc repro --pull``). An object missing on the remote is skipped: its
    stage then runs again, which is slow but not wrong."""
    from dvc.repo import Repo

    with Repo(str(root)) as repo:
        repo.stage_cache.pull(remote)
        objs = _uncached_objects(repo)
        if objs:
            try:
                repo.cloud.pull(objs, remote=remote)
            except Exception:  # dvc reports missing objects as several error types
                pass


def _uncached_objects(repo: Any) -> list[Any]:
    from dvc_data.hashfile.hash_info import HashInfo

    paths = {str(o.def_path) for st in repo.index.stages for o in st.outs if not o.use_cache}
    objs = set()
    for f in Path(repo.stage_cache.cache_dir).glob("*/*/*"):
        entry = yaml.safe_load(f.read_text()) or {}
        for out in entry.get("outs", []):
            if out.get("path") in paths and out.get("md5"):
                objs.add(HashInfo("md5", out["md5"]))
    return sorted(objs, key=lambda h: h.value)


def parallel_repro(
    root: Path,
    jobs: int | None = None,
    engine: Engine = "local",
    targets: Iterable[str] = (),
    address: str | None = None,
    say: Callable[[str], None] = print,
    force: bool = False,
    isolated: bool = False,
    git_url: str | None = None,
    workdir: str | None = None,
) -> Outcome:
    """The whole ``prefpipe repro``: matrix items and what they need on the engine, then the
    rest with plain ``dvc repro``.

    With ``force``, the selected matrix items run even if up to date (upstream stages do not).
    With ``isolated``, workers share no filesystem with this one (see the module docstring);
    ``git_url`` (default: the ``origin`` remote) is what they clone, ``workdir`` where.
    """
    jobs = jobs or os.cpu_count() or 1
    runner = make_runner(engine, address)  # fail on a missing engine before any work
    targets = tuple(targets)
    iso = None
    if isolated:  # upstream on the driver, pushed for the workers
        first = plan(root, targets)
        iso = isolated_setup(root, first, git_url, workdir)
        if first.upstream:
            say(f"upstream: dvc repro {' '.join(first.upstream)}")
            _dvc(["repro", *first.upstream], root)
    p = plan(root, targets, force=force, with_upstream=not isolated)
    if iso is not None:
        # Everything the workers need that they will not compute: upstream stages and matrix
        # items already up to date, their outputs and run-cache entries.
        needed = sorted({n for v in p.needs.values() for n in v if n not in p.items})
        say(f"pushing {len(needed)} stage outputs and the run-cache to DVC remote "
            f"'{iso.remote_name}'")  # fmt: skip
        try:
            push_run_cache(root, iso.remote_name, needed)
        except Exception as err:  # dvc raises its own error types, or the CLI exits non-zero
            detail = getattr(err, "stderr", None) or err
            raise IsolatedModeError(
                f"pushing to DVC remote '{iso.remote_name}' ({iso.remote_url}) failed: {detail}"
            ) from None
    where = f"{engine}, isolated clones of {iso.rev[:10]}" if iso else engine
    n_matrix = sum(i in p.needs for i in p.items)
    say(
        f"{n_matrix} of {len(p.matrix_all)} matrix items and {len(p.items) - n_matrix} upstream "
        f"stage items to run, {jobs} at a time on {where}"
    )

    def cmd_for(item: str) -> list[str]:
        forced = force and item in p.needs  # matrix items only; upstream stages never
        if iso is None:
            return item_command(item, forced)
        return isolated_command(item, p.needs[item], iso, forced)

    try:
        out = run_items(p.items, runner, jobs, root, say, cmd_for=cmd_for, shared_fs=iso is None)
    except Interrupted as stop:
        if iso is not None:  # what finished is on the remote: record it here too
            restore_items(root, stop.outcome.done, iso.remote_name, p.needs)
        raise KeyboardInterrupt from None
    if iso is not None:
        say(f"restoring {len(out.done)} items from the run-cache")
        restored, ran, lost = restore_items(root, out.done, iso.remote_name, p.needs)
        for item in ran:
            say(f"warning: {item} was not in the run-cache and ran again here")
        for item, why in lost.items():
            out.done.remove(item)
            out.failed[item] = why
        out.restored, out.reran = restored, ran
    if out.failed:
        return out
    say("aggregating: dvc repro")
    _dvc(["repro"] if not targets else ["repro", *targets], root)
    return out
