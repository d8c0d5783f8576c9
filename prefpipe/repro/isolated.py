"""Workers without the driver's filesystem: each clones the pushed commit and exchanges data
with the driver through the DVC remote's run-cache."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from prefpipe.repro.plan import Plan, stale
from prefpipe.repro.proc import git, worker_env
from prefpipe.repro.runcache import pull_run_cache, push_run_cache


class IsolatedModeError(RuntimeError):
    """The repo is not in a state that workers without a shared filesystem can reproduce."""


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


@dataclass(frozen=True)
class Worker:
    """How the driver starts an isolated worker: the caller's command line, which this package
    does not know."""

    argv: tuple[str, ...]
    """The words before the item's: ``PYTHON`` stands for the worker's interpreter. The command
    takes ``ITEM --git-url --rev --remote-name --remote-url [--needs=N]... [--workdir]
    [--force]`` and calls :func:`run_in_clone`."""
    code: tuple[str, ...] = ()
    """Paths (relative to the repo root) of the code workers run besides the stages' declared
    dependencies; like those, they must be committed."""

    def __post_init__(self) -> None:
        if not self.argv:
            raise ValueError("Worker.argv is empty: it must name the worker's command")


def isolated_setup(
    root: Path, p: Plan, git_url: str | None, workdir: str | None, code: Sequence[str] = ()
) -> Isolated:
    """Checks that workers cloning the pushed commit would compute what this workspace would.

    Args:
        code: paths checked for uncommitted changes besides ``p.sources``.

    Raises:
        IsolatedModeError: naming what to do (commit, push, add a DVC remote).
    """
    try:
        rev = git(["rev-parse", "HEAD"], root).strip()
    except subprocess.CalledProcessError:
        raise IsolatedModeError(f"{root} has no git commit: commit and push it first") from None
    if git_url is None:
        try:
            git_url = git(["remote", "get-url", "origin"], root).strip()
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
    dirty = _dirty_sources(root, (*p.sources, *code))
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
    prefix = git(["rev-parse", "--show-prefix"], root).strip()  # the DVC repo may be a subdir
    fields = git(["status", "--porcelain=v1", "-z", "--untracked-files=all"], root).split("\0")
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
        refs = git(["ls-remote", "--heads", "--tags", git_url], root).split()[::2]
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


def isolated_command(
    worker: Worker, item: str, needs: Sequence[str], iso: Isolated, force: bool
) -> list[str]:
    """What the driver hands an engine for one item: ``worker.argv`` with the item's options
    (the worker then calls :func:`run_in_clone`)."""
    cmd = [*worker.argv, item, "--git-url", iso.git_url]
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
    # Stage commands import the project's code from the clone, not from where it is installed.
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
    still = stale(root, list(ordered))
    tail = "\n".join(text.splitlines()[-15:])
    lost = {i: f"not restored from the run-cache:\n{tail}" for i in ordered if i in still}
    restored = [i for i in ordered if i not in ran and i not in lost]
    return restored, [i for i in ran if i not in lost], lost
