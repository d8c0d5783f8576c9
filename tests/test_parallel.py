from __future__ import annotations

import os
import re
import sys
import threading
import time
from pathlib import Path

import pytest

from prefpipe.parallel import EngineMissing, make_runner, run_items


class FakeRunner:
    """Records order and concurrency; fails the items it is told to."""

    def __init__(self, fail: set[str] = frozenset(), delay: float = 0.05):
        self.fail, self.delay = fail, delay
        self.started: list[str] = []
        self.active = 0
        self.max_active = 0
        self.lock = threading.Lock()

    def run(self, item: str, cmd: list[str], cwd: Path, log: Path) -> int:
        with self.lock:
            self.started.append(item)
            self.active += 1
            self.max_active = max(self.max_active, self.active)
        time.sleep(self.delay)
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(
            f"Running stage '{item}'\nline\nboom\n"
            if item in self.fail
            else f"Running stage '{item}'\n"
        )
        with self.lock:
            self.active -= 1
        return 1 if item in self.fail else 0

    def cancel(self) -> None:
        pass


ITEMS = {
    "sweep@a": (),
    "sweep@b": (),
    "sweep@c": (),
    "evaluate@a": ("sweep@a",),
    "evaluate@b": ("sweep@b",),
    "evaluate@c": ("sweep@c",),
}


def test_items_wait_for_their_dependencies_and_jobs_bounds_concurrency(tmp_path: Path) -> None:
    r = FakeRunner()
    out = run_items(ITEMS, r, jobs=2, cwd=tmp_path, say=lambda m: None)
    assert sorted(out.done) == sorted(ITEMS)
    for item, deps in ITEMS.items():
        for d in deps:
            assert r.started.index(d) < r.started.index(item)
    assert r.max_active == 2


def test_a_failed_item_skips_its_dependents_only(tmp_path: Path) -> None:
    lines: list[str] = []
    out = run_items(ITEMS, FakeRunner(fail={"sweep@b"}), jobs=2, cwd=tmp_path, say=lines.append)
    assert set(out.failed) == {"sweep@b"} and "boom" in out.failed["sweep@b"]
    assert out.skipped == ["evaluate@b"]
    assert sorted(out.done) == ["evaluate@a", "evaluate@c", "sweep@a", "sweep@c"]
    assert any("failed" in line and "sweep@b" in line for line in lines)
    assert lines[-1].startswith("[6/6]")


def test_missing_engine_is_one_clear_message(monkeypatch) -> None:
    import builtins

    real = builtins.__import__

    def no_ray(name, *a, **k):
        if name in ("ray", "submitit"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(EngineMissing, match=r"pip install 'prefpipe\[ray\]'"):
        make_runner("ray")
    with pytest.raises(EngineMissing, match=r"pip install 'prefpipe\[slurm\]'"):
        make_runner("slurm")


# --- the real thing: the smoke pipeline in temporary copies ---------------------------------

import shutil  # noqa: E402
import subprocess  # noqa: E402

import yaml  # noqa: E402

from tests.test_e2e import _copy_repo, _sh  # noqa: E402


def _artifact_hashes(repo: Path) -> dict[str, str]:
    """md5 of every cached data artifact in dvc.lock (metrics and recordings hold wall times and
    random chunk ids, so they are left out)."""
    lock = yaml.safe_load((repo / "dvc.lock").read_text())
    out = {}
    for stage in lock["stages"].values():
        for o in stage.get("outs", []):
            if o["path"].startswith("data/"):
                out[o["path"]] = o["md5"]
    return out


@pytest.fixture(scope="module")
def sequential(tmp_path_factory) -> Path:
    repo = tmp_path_factory.mktemp("seq")
    _copy_repo(repo)
    shutil.copy(repo / "profiles" / "smoke.yaml", repo / "params.yaml")
    _sh(["git", "init", "-q"], repo)
    _sh(["dvc", "repro"], repo)
    return repo


@pytest.mark.e2e
@pytest.mark.parametrize("engine", ["local", "ray"])
def test_parallel_repro_matches_sequential(sequential: Path, tmp_path: Path, engine: str) -> None:
    if engine == "ray":
        pytest.importorskip("ray")
    repo = tmp_path / "par"
    repo.mkdir()
    _copy_repo(repo)
    shutil.copy(repo / "profiles" / "smoke.yaml", repo / "params.yaml")
    _sh(["git", "init", "-q"], repo)
    out = _sh(["prefpipe", "repro", "--jobs", "2", "--engine", engine], repo)
    assert "matrix items to run, 2 at a time" in out
    assert re.search(r"8 done \(0 from cache\), 0 failed, 0 skipped", out), out[-2000:]
    seq, par = _artifact_hashes(sequential), _artifact_hashes(repo)
    assert seq.keys() == par.keys() and len(seq) >= 12
    assert seq == par
    status = subprocess.run(
        ["dvc", "status"],
        cwd=repo,
        capture_output=True,
        text=True,
        env=dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}"),
    )
    assert "up to date" in status.stdout, status.stdout
