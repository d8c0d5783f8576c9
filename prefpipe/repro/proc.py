"""Running commands: the workers' environment, dvc and git calls, stopping a process group."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

PYTHON = "{python}"
"""Stands for the interpreter in a worker's command; each worker puts its own there (a cluster
node's Python need not live where the driver's does)."""

GRACE_SECONDS = 20.0
"""How long an interrupted worker gets to stop its stage cleanly before it is killed."""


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


def dvc(
    args: list[str], cwd: Path, capture: bool = False, env: dict[str, str] | None = None
) -> str:
    """Runs this interpreter's ``dvc`` in ``cwd``; returns its stdout if ``capture``.

    Raises:
        subprocess.CalledProcessError: dvc exited non-zero (``stderr``: the tail of its output
            if captured).
    """
    cmd = [sys.executable, "-m", "dvc", *args]
    res = subprocess.run(cmd, cwd=cwd, capture_output=capture, text=True, env=env or worker_env())
    if res.returncode != 0:
        tail = (res.stderr or res.stdout or "")[-2000:] if capture else ""
        raise subprocess.CalledProcessError(res.returncode, cmd, res.stdout, tail)
    return res.stdout if capture else ""


def git(args: list[str], cwd: Path) -> str:
    """``git args`` in ``cwd``; its stdout.

    Raises:
        subprocess.CalledProcessError: git exited non-zero (with its stderr).
    """
    res = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if res.returncode != 0:
        raise subprocess.CalledProcessError(res.returncode, ["git", *args], res.stdout, res.stderr)
    return res.stdout


def interrupt(procs: Iterable[subprocess.Popen[bytes]], grace: float = GRACE_SECONDS) -> None:
    """Stops each process's group (started with ``start_new_session=True``): SIGINT first, so
    dvc stops its stage cleanly, then SIGKILL for a group whose leader has not exited within
    ``grace`` seconds (one deadline for all)."""
    procs = list(procs)
    for p in procs:
        _signal_group(p, signal.SIGINT)
    deadline = time.monotonic() + grace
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


_GUARD = """\
import os, signal, sys, time
pgid, grace = int(sys.argv[1]), float(sys.argv[2])
sys.stdin.buffer.read()  # EOF: the process that started this one closed its end, or died
def alive():
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
if alive():
    os.killpg(pgid, signal.SIGINT)
    deadline = time.monotonic() + grace
    while alive() and time.monotonic() < deadline:
        time.sleep(0.2)
    if alive():
        os.killpg(pgid, signal.SIGKILL)
"""


@contextlib.contextmanager
def group_dies_with_me(pgid: int, grace: float = GRACE_SECONDS) -> Iterator[None]:
    """While the block runs, a watchdog process stops the process group ``pgid`` (SIGINT, then
    SIGKILL after ``grace`` seconds) as soon as this process ends, however it ends: a Ray worker
    killed with its node leaves no item running on, writing into the workspace beside its
    retry. On leaving the block normally the watchdog stops what is left of the group (nothing,
    once its leader was waited for) and exits.

    A pipe carries no data: the watchdog waits for end-of-file, which the kernel delivers when
    the write end's only holder (this process) closes it or exits."""
    read_end, write_end = os.pipe()  # not inherited by other children (PEP 446)
    guard = subprocess.Popen(
        [sys.executable, "-c", _GUARD, str(pgid), str(grace)],
        stdin=read_end,
        start_new_session=True,  # outlives this process's group
    )
    os.close(read_end)
    try:
        yield
    finally:
        os.close(write_end)
        try:
            guard.wait(timeout=grace + 10)
        except subprocess.TimeoutExpired:
            guard.kill()
