"""Atomic writes: a killed stage leaves no half-written output that looks whole."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


class OutputPathError(ValueError):
    """An output path cannot be written as asked (a folder where a file goes)."""


@contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yields a temporary path next to ``path``; renames it onto ``path`` only on success.

    Works for files and directories: whatever the caller creates at the yielded path replaces
    ``path`` in one rename at the end. On an exception nothing at ``path`` is touched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_leftovers(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    tmp.unlink()
    try:
        yield tmp
        if path.is_dir() and not path.is_symlink():
            if not tmp.is_dir():
                raise OutputPathError(f"{path}: is a folder; this output is a file")
            shutil.rmtree(path)  # a folder output replaces the previous folder as a whole
        os.replace(tmp, path)
    finally:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            tmp.unlink()


def remove_leftovers(path: Path) -> list[Path]:
    """Removes the temporary siblings of ``path`` that a killed :func:`atomic_path` left behind
    (``.<name>.<8 random characters>.tmp``, as ``tempfile.mkstemp`` names them)."""
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.[A-Za-z0-9_]{{8}}\.tmp$")
    removed = []
    for old in path.parent.iterdir():
        if pattern.match(old.name):
            if old.is_dir() and not old.is_symlink():
                shutil.rmtree(old, ignore_errors=True)
            else:
                old.unlink(missing_ok=True)
            removed.append(old)
    return removed


def save_npz(path: Path | str, **arrays: np.ndarray) -> None:
    """Like ``np.savez_compressed`` (and loadable by ``np.load(allow_pickle=False)``), but with
    fixed zip timestamps, so the same arrays give the same bytes and the same DVC hash."""
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(arr), allow_pickle=False)


def write_json(obj: Any, path: Path | str) -> None:
    """Writes ``obj`` as indented JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")


def write_metrics(metrics: dict[str, Any], path: Path | str) -> None:
    """Writes a stage's metrics as JSON; a non-finite number becomes null (JSON has no NaN)."""
    write_json(_finite(metrics), path)


def _finite(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


def write_tsv(rows: list[dict[str, Any]], path: Path | str) -> None:
    """Writes rows of equal keys as a TSV (DVC plots read it), atomically."""
    with atomic_path(path) as tmp:
        if not rows:
            tmp.write_text("")
            return
        keys = list(rows[0])
        lines = ["\t".join(keys)] + ["\t".join(_fmt(r[k]) for k in keys) for r in rows]
        tmp.write_text("\n".join(lines) + "\n")


def _fmt(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)
