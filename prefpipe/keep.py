"""A stage that fails under ``dvc repro`` leaves its previous outputs as they were.

DVC removes a stage's outputs before it runs the stage's command (only ``persist: true``
outputs are spared, and persist turns the run-cache off, which ``prefpipe repro
--no-shared-fs`` needs). A stage that then refuses its input would leave nothing: the last good
labels, model or policy gone, and the ``cache: false`` metrics with them, which no ``dvc
checkout`` brings back. :func:`previous_outputs_kept` wraps a stage's body:

- when the body succeeds, it copies the stage's ``cache: false`` files (metrics JSON, plot TSV)
  into DVC's local cache under their md5, as DVC's own run-cache does for a metrics file, so
  that the next failure finds them;
- when the body fails (a refusal, exit code 2, or any exception), every output that the item's
  entry in ``dvc.lock`` records and the workspace now lacks or holds other bytes of is put back
  from the cache objects that entry names, each written to a temporary path, checked against
  its md5 and renamed into place (never half-written); then the failure goes on, so
  ``dvc repro`` still fails and records nothing. It says on stderr what it restored and what it
  could not (an output never recorded, or whose copy is not in the cache).

Outside ``dvc repro`` (no ``DVC_STAGE`` in the environment: a stage command run by hand, or
by a test) both steps do nothing: nothing was removed, and a stage writes its outputs
atomically. The stage's command runs in the folder of ``dvc.yaml`` (this pipeline sets no
``wdir``), whose ``dvc.lock`` and output paths are read relative to it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml

from prefpipe.io import atomic_path

DVC_STAGE = "DVC_STAGE"
"""The environment variable DVC sets for a stage's command: the item's address."""


class _NotRestored(Exception):
    """One output cannot be restored; the message says why."""


def running_item() -> str | None:
    """The stage item ``dvc repro`` is running (``label@lunar-0``), or None outside DVC."""
    address = os.environ.get(DVC_STAGE, "")
    return address.rpartition(":")[2] or None


def _md5(path: Path) -> str:
    h = hashlib.md5()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class _Cache:
    """DVC's local cache, as the repo's config places it (DVC's own API finds it)."""

    def __init__(self) -> None:
        from dvc.repo import Repo

        with Repo() as repo:
            self._paths = {
                "md5": Path(repo.cache.local.path),
                "": Path(repo.cache.legacy.path),
            }

    def path(self, md5: str, kind: str = "md5") -> Path:
        """Where the object ``md5`` lies (``kind``: ``hash`` of the lock entry, md5 or none)."""
        base = self._paths["md5" if kind == "md5" else ""]
        return base / md5[:2] / md5[2:]

    def put(self, path: Path) -> None:
        """Copies the file ``path`` into the cache under its md5, read-only like DVC's own."""
        dst = self.path(_md5(path))
        if dst.is_file():
            return
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
        shutil.copyfile(path, tmp)
        os.chmod(tmp, 0o444)
        os.replace(tmp, dst)

    def manifest(self, md5: str, kind: str) -> list[dict[str, Any]]:
        """The file list of a folder object (``<md5>.dir``): relpath and md5 of each file."""
        obj = self.path(md5, kind)
        if not obj.is_file():
            raise _NotRestored("its file list is not in DVC's cache")
        entries = json.loads(obj.read_text())
        if not isinstance(entries, list):
            raise _NotRestored(f"{obj} is not a DVC folder listing")
        return entries


def _matches(path: Path, md5: str, kind: str, cache: _Cache) -> bool:
    """Whether ``path`` holds exactly the output dvc.lock records as ``md5``."""
    if not md5.endswith(".dir"):
        return path.is_file() and _md5(path) == md5
    if not path.is_dir():
        return False
    want = {e["relpath"]: e["md5"] for e in cache.manifest(md5, kind)}
    have = {str(p.relative_to(path)): p for p in path.rglob("*") if p.is_file()}
    return set(have) == set(want) and all(_md5(have[r]) == m for r, m in want.items())


def _copy_checked(src: Path, dst: Path, md5: str) -> None:
    if not src.is_file():
        raise _NotRestored("its copy is not in DVC's cache")
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    if _md5(dst) != md5:
        raise _NotRestored(f"the cache's copy {src} does not have md5 {md5}")


def _restore(path: Path, md5: str, kind: str, cache: _Cache) -> None:
    with atomic_path(path) as tmp:
        if md5.endswith(".dir"):
            tmp.mkdir()
            for e in cache.manifest(md5, kind):
                _copy_checked(cache.path(e["md5"], kind), tmp / e["relpath"], e["md5"])
        else:
            _copy_checked(cache.path(md5, kind), tmp, md5)


def _lock_outs(item: str, lock: Path) -> list[dict[str, Any]] | None:
    if not lock.is_file():
        return None
    stages = (yaml.safe_load(lock.read_text()) or {}).get("stages", {})
    entry = stages.get(item)
    return None if entry is None else list(entry.get("outs", []))


def restore_previous(item: str, lock: Path = Path("dvc.lock")) -> list[str]:
    """Puts back the outputs of ``item`` that ``lock`` records, where the workspace differs.

    Returns:
        one line per output: kept (unchanged), restored, or not restored and why.
    """
    outs = _lock_outs(item, lock)
    if outs is None:
        return [f"{lock} records no previous run of {item}: there is nothing to restore"]
    cache = _Cache()
    said = []
    for out in outs:
        path, md5, kind = Path(out["path"]), str(out.get("md5", "")), str(out.get("hash", ""))
        try:
            if not md5:
                raise _NotRestored(f"{lock} records no md5 for it")
            if _matches(path, md5, kind, cache):
                said.append(f"{path}: unchanged")
                continue
            _restore(path, md5, kind, cache)
            said.append(f"{path}: restored from DVC's cache")
        except (_NotRestored, OSError, ValueError, KeyError) as why:
            said.append(f"{path}: NOT restored ({why})")
    return said


def keep_uncached(paths: Iterable[Path]) -> None:
    """Copies the ``cache: false`` files ``paths`` into DVC's local cache (see module doc)."""
    files = [Path(p) for p in paths if Path(p).is_file()]
    if files:
        cache = _Cache()
        for f in files:
            cache.put(f)


def _succeeded(err: BaseException) -> bool:
    code = getattr(err, "exit_code", getattr(err, "code", 1))
    return type(err).__name__ == "Exit" and code in (0, None)


@contextmanager
def previous_outputs_kept(
    uncached: Iterable[Path], say: Callable[[str], None] = print
) -> Iterator[None]:
    """Under ``dvc repro``: a failed body leaves the item's previous outputs, a successful one
    keeps copies of its ``cache: false`` files ``uncached`` for that (see the module doc).

    ``say`` prints what was restored (the stages pass their stderr progress line).
    """
    item = running_item()
    try:
        yield
    except BaseException as err:
        if item is None or _succeeded(err):
            raise
        try:
            lines = restore_previous(item)
        except Exception as why:  # never hide the stage's own error behind this one
            lines = [f"the previous outputs could not be restored ({why!r})"]
        say(f"[{item}] failed; its previous outputs, as dvc.lock records them:")
        for line in lines:
            say(f"[{item}]   {line}")
        raise
    if item is not None:
        try:
            keep_uncached(uncached)
        except OSError as why:  # the outputs stand; only a later failure could not restore them
            say(f"[{item}] warning: no copy of its cache: false outputs was kept ({why})")
