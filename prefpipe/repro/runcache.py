"""Moving DVC's run-cache through a remote, with the ``cache: false`` outputs it records.

DVC records no run-cache entry for a stage with a ``cache: false`` file under ``outs`` (only
under ``metrics`` or ``plots``; iterative/dvc#8738), and every stage of this pipeline keeps its
metrics JSON there: nothing a worker ran could be restored anywhere else. :func:`save_run_cache`
records those entries as DVC does for metrics, committing the ``cache: false`` files to the
cache.

DVC's ``push --run-cache`` sends the run entries and the targets' cached outputs, but not the
``cache: false`` outputs an entry records, although the entry needs them in the cache; without
them a clone cannot restore the stage and runs it again. These helpers move those objects too.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from prefpipe.repro.plan import address
from prefpipe.repro.proc import dvc


def push_run_cache(root: Path, remote: str, targets: Sequence[str]) -> None:
    """``dvc push --run-cache targets`` plus the cache: false outputs of every run entry, once
    the up-to-date targets have their entries (:func:`save_run_cache`).

    Raises:
        subprocess.CalledProcessError: ``dvc push`` failed.
    """
    if targets:
        save_run_cache(root, targets)
    dvc(["push", "--run-cache", "-r", remote, *targets], root, capture=True)
    from dvc.repo import Repo

    with Repo(str(root)) as repo:
        objs = _uncached_objects(repo)
        if objs:
            repo.cloud.push(objs, remote=remote)


def save_run_cache(root: Path, targets: Sequence[str]) -> list[str]:
    """Records a run-cache entry for every target that is up to date, as ``dvc repro`` does
    after running a stage whose ``cache: false`` outputs are all metrics or plots.

    Returns:
        the targets recorded; a stale target is not (its outputs are not what its inputs give).
    """
    from dvc.repo import Repo

    saved = []
    root = root.resolve()
    # DVC's run-cache resolves the stage file against the working directory, as its command
    # line runs in the repo: the process's directory changes for the call (the driver and a
    # worker call it before they start any thread).
    with contextlib.chdir(root), Repo(str(root)) as repo, repo.lock:
        wanted = set(targets)  # plan()'s names: DVC would resolve a target against the cwd
        for stage in repo.index.stages:
            name = address(stage, root)
            if name in wanted and not stage.changed():
                stage.save()  # hashes deps and outs, then writes the entry (DVC's own steps)
                saved.append(name)
    return saved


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
