"""Moving DVC's run-cache through a remote, with the ``cache: false`` outputs it records.

DVC's ``push --run-cache`` sends the run entries and the targets' cached outputs, but not the
``cache: false`` outputs (metrics, plots) an entry records, although ``dvc repro`` commits them
to the cache for that entry; without them a clone cannot restore the stage and runs it again.
These helpers move those objects too.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from prefpipe.repro.proc import dvc


def push_run_cache(root: Path, remote: str, targets: Sequence[str]) -> None:
    """``dvc push --run-cache targets`` plus the cache: false outputs of every run entry.

    Raises:
        subprocess.CalledProcessError: ``dvc push`` failed.
    """
    dvc(["push", "--run-cache", "-r", remote, *targets], root, capture=True)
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
