"""The reproducibility footer: what ran, from which code and params, with which versions, how long.

Everything here degrades to a plain "unknown": a report is still written outside a git checkout
or with a package missing.
"""

from __future__ import annotations

import hashlib
import subprocess
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from prefpipe.report.inputs import OMEGA_STAGES, SEED_STAGES, TASK_STAGES, TaskInputs

PACKAGES = ("torch", "stable-baselines3", "gymnasium", "dvc", "rerun-sdk", "numpy")


def file_hash(path: Path | None) -> str:
    """First 12 hex digits of the file's SHA-256, or why there is none."""
    if path is None:
        return "unknown (no params file given)"
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]
    except OSError as err:
        return f"unknown ({err.strerror or err})"


def _git(args: Sequence[str], cwd: Path) -> str | None:
    try:
        res = subprocess.run(
            ["git", *args], cwd=cwd, capture_output=True, text=True, timeout=20, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return res.stdout.strip() if res.returncode == 0 else None


def git_state(cwd: Path) -> dict[str, Any]:
    """``revision`` (short hash or "unknown") and ``dirty`` (True / False / None: unknown)."""
    rev = _git(["rev-parse", "--short=12", "HEAD"], cwd)
    if rev is None:
        return {"revision": "unknown (not a git checkout, or git missing)", "dirty": None}
    status = _git(["status", "--porcelain", "--untracked-files=no"], cwd)
    return {"revision": rev, "dirty": None if status is None else bool(status)}


def versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def timings(inputs: Sequence[TaskInputs]) -> dict[str, Any]:
    """Wall seconds per stage (summed over its items) and in all, from metrics' wall_seconds."""
    per: dict[str, dict[str, float]] = {}

    def add(stage: str, m: dict[str, Any] | None) -> None:
        if m is not None and m.get("wall_seconds") is not None:
            t = per.setdefault(stage, {"seconds": 0.0, "items": 0})
            t["seconds"] += float(m["wall_seconds"])
            t["items"] += 1

    for inp in inputs:
        for stage in SEED_STAGES:
            for m in inp.per_seed[stage]:
                add(stage, m)
        for stage in TASK_STAGES:
            add(stage, inp.per_task[stage])
        for stage in OMEGA_STAGES:
            for ms in inp.per_omega[stage].values():
                for m in ms:
                    add(stage, m)
    order = [*SEED_STAGES[:5], *TASK_STAGES[:2], "sweep", "evaluate", "evaluate_baseline", "ztest"]
    stages = [{"stage": s, **per[s]} for s in order if s in per]
    return {"stages": stages, "total_seconds": sum(s["seconds"] for s in stages)}


def footer(params_path: Path | None, profile: str, seeds: Sequence[int]) -> dict[str, Any]:
    cwd = Path(params_path).resolve().parent if params_path is not None else Path.cwd()
    return {
        "profile": profile,
        "params_hash": file_hash(params_path),
        "params_path": str(params_path) if params_path is not None else None,
        **git_state(cwd),
        "versions": versions(),
        "seeds": list(seeds),
    }
