"""Fixtures of the cluster tests: the smoke pipeline run sequentially, copies of the repo with a
bare git origin and a DVC remote, and what the tests check in a DVC cache or remote.

The Slurm cluster is started outside (``.ci/slurm.sh up``, as ``make test-cluster`` does); the
Ray cluster is started here. With ``PREFPIPE_CLUSTER_TESTS=required`` (make test-cluster) a
missing cluster fails the tests instead of skipping them.
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from tests.repro.test_isolated import git
from tests.repro.test_repro_e2e import _smoke_params
from tests.test_e2e import _copy_repo, _sh

TASKS = ["lunar"]
"""One task: what is parallel, and what a lost node does, does not depend on which tasks run."""


def unavailable(why: str) -> None:
    if os.environ.get("PREFPIPE_CLUSTER_TESTS") == "required":
        pytest.fail(why)
    pytest.skip(why)


def env() -> dict[str, str]:
    return dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")


def smoke_copy(repo: Path) -> Path:
    repo.mkdir(parents=True, exist_ok=True)
    _copy_repo(repo)
    _smoke_params(repo, TASKS)
    return repo


def with_remotes(tmp: Path) -> tuple[Path, Path]:
    """A smoke copy at ``tmp``/driver, committed and pushed to a bare ``origin``, with a local
    DVC remote as its default; returns (driver, remote)."""
    origin, remote, drv = tmp / "origin.git", tmp / "dvc-remote", tmp / "driver"
    remote.mkdir()
    smoke_copy(drv)
    git(["init", "-q", "--bare", str(origin)], tmp)
    git(["init", "-q"], drv)
    git(["add", "-A"], drv)
    git(["commit", "-qm", "smoke"], drv)
    git(["remote", "add", "origin", str(origin)], drv)
    git(["push", "-q", "origin", "HEAD:main"], drv)
    _sh(["dvc", "remote", "add", "--local", "-d", "store", str(remote)], drv)
    return drv, remote


@pytest.fixture(scope="session")
def sequential(tmp_path_factory) -> Path:
    """The smoke pipeline (one task) through plain sequential ``dvc repro``."""
    repo = smoke_copy(tmp_path_factory.mktemp("seq"))
    _sh(["git", "init", "-q"], repo)
    _sh(["dvc", "repro"], repo)
    return repo


def lock_md5s(repo: Path) -> dict[str, str]:
    """md5 of every data output in dvc.lock (metrics hold wall times, so they are left out)."""
    lock = yaml.safe_load((repo / "dvc.lock").read_text())
    return {
        o["path"]: o["md5"]
        for st in lock["stages"].values()
        for o in st.get("outs", [])
        if o["path"].startswith("data/")
    }


def same_outputs(got: Path, want: Path) -> None:
    from tests.repro.test_repro_e2e import _same_artifacts

    g, w = lock_md5s(got), lock_md5s(want)
    assert g.keys() == w.keys() and len(g) >= 8, sorted(g.keys() ^ w.keys())
    _same_artifacts(got, want)  # byte for byte; query clips by their decoded frames


def item_logs(repo: Path) -> dict[str, str]:
    return {
        p.name.removesuffix(".log"): p.read_text(errors="replace")
        for p in (repo / ".prefpipe" / "logs").glob("*.log")
    }


def where_ran(logs: dict[str, str]) -> dict[str, str]:
    """Item -> the first line of its log: where the engine ran it."""
    return {
        i: m[1] for i, t in logs.items() if (m := re.match(r"prefpipe: ran on (.*)", t)) is not None
    }


def objects_intact(store: Path) -> int:
    """Checks that every object under a DVC cache or remote (``files/md5``) holds what its name
    says (a half-written file would not); returns how many there are."""
    n = 0
    for p in (store / "files" / "md5").glob("*/*"):
        name = p.parent.name + p.name.removesuffix(".dir")
        assert hashlib.md5(p.read_bytes()).hexdigest() == name, f"{p} is not what it names"
        n += 1
    return n


def status_clean(repo: Path) -> None:
    out = _sh(["dvc", "status"], repo)
    assert "up to date" in out, out


def wait_until(cond: Callable[[], object], seconds: float, what: str) -> object:
    deadline = time.monotonic() + seconds
    while True:
        got = cond()
        if got:
            return got
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.5)


def start(cmd: list[str], cwd: Path, log: Path) -> subprocess.Popen[bytes]:
    """``cmd`` in the background, its output in ``log``."""
    f = open(log, "wb")  # the child holds it; closed with this process
    return subprocess.Popen(cmd, cwd=cwd, env=env(), stdout=f, stderr=subprocess.STDOUT)


def finish(p: subprocess.Popen[bytes], log: Path, seconds: float = 1500) -> tuple[int, str]:
    try:
        rc = p.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        p.kill()
        raise
    return rc, log.read_text(errors="replace")


def cmdlines() -> dict[int, str]:
    """pid -> command line of every process here."""
    out = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                out[int(d.name)] = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                pass
    return out


def ancestors(pid: int) -> list[int]:
    chain = []
    while pid > 1:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            break
        pid = int(stat.rsplit(")", 1)[1].split()[1])
        chain.append(pid)
    return chain
