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


class LosingRunner(FakeRunner):
    """An engine that loses one item (a Ray task that died after its retry, a killed job)."""

    def run(self, item: str, cmd: list[str], cwd: Path | None, log: Path) -> int:
        if item == "sweep@b":
            raise RuntimeError("worker node died")
        return super().run(item, cmd, cwd, log)


def test_an_item_the_engine_loses_fails_alone(tmp_path: Path) -> None:
    out = run_items(ITEMS, LosingRunner(), jobs=2, cwd=tmp_path, say=lambda m: None)
    assert set(out.failed) == {"sweep@b"} and "worker node died" in out.failed["sweep@b"]
    assert out.skipped == ["evaluate@b"] and len(out.done) == 4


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


def test_slurm_engine_runs_items_through_submitit(tmp_path: Path) -> None:
    """No Slurm here: submitit's local executor runs the same job objects, pickled through its
    folder, that sbatch would; the worker's own Python and single-threaded env are used."""
    pytest.importorskip("submitit")
    from prefpipe.parallel import LOG_DIR, PYTHON, SlurmRunner

    runner = SlurmRunner(folder=tmp_path / "submitit", cluster="local", batch_seconds=0.5)
    code = "import os, sys; print(sys.executable, os.environ['OMP_NUM_THREADS']); sys.exit(3)"
    log = tmp_path / "logs" / "x.log"
    assert runner.run("x", [PYTHON, "-c", code], None, log) == 3
    assert log.read_text().split() == [sys.executable, "1"]
    # Items ready at the same time go in as one job array; their dependents in a later one.
    items = {"sweep@a": (), "sweep@b": (), "sweep@c": (), "evaluate@a": ("sweep@a",)}
    out = run_items(
        items,
        runner,
        jobs=3,
        cwd=tmp_path,
        say=lambda m: None,
        cmd_for=lambda i: [PYTHON, "-c", f"print('{i}')"],
        shared_fs=False,
    )
    assert sorted(out.done) == sorted(items) and not out.failed
    assert runner.arrays == [1, 3, 1]
    assert (tmp_path / LOG_DIR / "evaluate@a.log").read_text().strip() == "evaluate@a"


# --- the real thing: the smoke pipeline in temporary copies ---------------------------------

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


def _smoke_params(repo: Path, tasks: list[str]) -> None:
    """The smoke profile for fewer tasks: what is parallel here does not depend on which tasks
    run, and every task runs through the whole pipeline in tests/test_e2e.py (keeps CI short)."""
    text = (repo / "profiles" / "smoke.yaml").read_text()
    new = re.sub(r"(?m)^tasks: \[.*\]$", f"tasks: [{', '.join(tasks)}]", text)
    assert new != text
    (repo / "params.yaml").write_text(new)


def _n_matrix(repo: Path) -> int:
    """sweep + evaluate items: task x Omega x seed, twice."""
    p = yaml.safe_load((repo / "params.yaml").read_text())
    return 2 * len(p["tasks"]) * len(p["omegas"]) * len(p["seeds"])


@pytest.fixture(scope="module")
def sequential(tmp_path_factory) -> Path:
    repo = tmp_path_factory.mktemp("seq")
    _copy_repo(repo)
    _smoke_params(repo, ["lunar", "social_nav"])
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
    _smoke_params(repo, ["lunar", "social_nav"])
    _sh(["git", "init", "-q"], repo)
    out = _sh(["prefpipe", "repro", "--jobs", "2", "--engine", engine], repo)
    n = _n_matrix(repo)
    m = re.search(rf"{n} of {n} matrix items and (\d+) upstream stage items to run, 2 at", out)
    assert m and int(m[1]) == 10, out[-2000:]  # two tasks' baselines, rollouts, ... side by side
    done = n + int(m[1])
    assert f"{done} done (0 from cache), 0 failed, 0 skipped" in out, out[-2000:]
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


# --- no shared filesystem: workers clone the pushed commit, data goes through the DVC remote --

from prefpipe.parallel import IsolatedModeError, isolated_setup, plan  # noqa: E402

TOY = """\
stages:
  prep:
    cmd: python -c "open('prep.txt','w').write(open('src.txt').read() * 2)"
    deps: [src.txt]
    outs: [prep.txt]
  sweep:
    matrix:
      k: [1, 2, 3]
    cmd: python -c "import sys, json; k=${item.k};
      k == int(open('fail.txt').read()) and sys.exit(1);
      open(f'out{k}.txt','w').write(open('prep.txt').read() + str(k));
      json.dump(dict(k=k), open(f'm{k}.json','w'))"
    deps: [prep.txt, fail.txt]
    outs: ["out${item.k}.txt"]
    metrics:
      - m${item.k}.json:
          cache: false
  evaluate:
    matrix:
      k: [1, 2, 3]
    cmd: python -c "open('ev${item.k}.txt','w').write(open('out${item.k}.txt').read() + '!')"
    deps: ["out${item.k}.txt"]
    outs: ["ev${item.k}.txt"]
"""


def _git(args: list[str], cwd: Path) -> str:
    return _sh(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd)


def _toy(tmp_path: Path, fail: int) -> tuple[Path, Path, Path]:
    """A bare git origin, a DVC remote directory and a driver clone of a toy pipeline whose
    sweep item ``fail`` exits 1."""
    origin, remote, drv = tmp_path / "origin.git", tmp_path / "dvc-remote", tmp_path / "driver"
    remote.mkdir()
    _git(["init", "-q", "--bare", str(origin)], tmp_path)
    _git(["clone", "-q", str(origin), str(drv)], tmp_path)
    (drv / "dvc.yaml").write_text(TOY)
    (drv / "src.txt").write_text("s")
    (drv / "fail.txt").write_text(str(fail))
    _sh(["dvc", "init", "-q"], drv)
    _sh(["dvc", "config", "core.analytics", "false"], drv)
    # The remote lives in config.local, which a clone does not get: the driver must pass it.
    _sh(["dvc", "remote", "add", "--local", "-d", "store", str(remote)], drv)
    _git(["add", "-A"], drv)
    _git(["commit", "-qm", "toy"], drv)
    _git(["push", "-q", "origin", "HEAD"], drv)
    return origin, remote, drv


def test_no_shared_fs_refuses_what_workers_could_not_reproduce(tmp_path: Path) -> None:
    _, _, drv = _toy(tmp_path, fail=0)
    p = plan(drv)
    assert isolated_setup(drv, p, None, None).remote_url == str(tmp_path / "dvc-remote")
    (drv / "fail.txt").write_text("2")
    with pytest.raises(IsolatedModeError, match=r"uncommitted changes .*: fail.txt"):
        isolated_setup(drv, p, None, None)
    _git(["commit", "-qam", "not pushed"], drv)
    with pytest.raises(IsolatedModeError, match=r"is not on .*origin.git: git push it first"):
        isolated_setup(drv, p, None, None)
    _git(["push", "-q", "origin", "HEAD"], drv)
    (drv / "notes.txt").write_text("not a dependency")  # untracked, read by no stage: fine
    isolated_setup(drv, p, None, None)
    _git(["mv", "src.txt", "moved.txt"], drv)  # a staged rename: its source is a dependency
    with pytest.raises(IsolatedModeError, match=r"uncommitted changes .*src.txt"):
        isolated_setup(drv, p, None, None)
    _git(["mv", "moved.txt", "src.txt"], drv)
    _sh(["dvc", "remote", "remove", "--local", "store"], drv)
    with pytest.raises(IsolatedModeError, match="no default DVC remote"):
        isolated_setup(drv, p, None, None)


def test_no_shared_fs_reports_a_failed_item_and_restores_the_others(tmp_path: Path) -> None:
    _, remote, drv = _toy(tmp_path, fail=2)
    nodes = tmp_path / "nodes"
    res = subprocess.run(
        ["prefpipe", "repro", "--no-shared-fs", "--jobs", "2", "--workdir", str(nodes)],
        cwd=drv,
        capture_output=True,
        text=True,
        env=dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}"),
    )
    err = res.stderr
    assert res.returncode == 1, err
    assert "4 done (0 from cache), 1 failed, 1 skipped" in err
    assert "4 restored from the run-cache, 0 ran again here" in err
    assert "sweep@2 failed; last lines of its log" in err and "its clone is kept" in err
    assert (drv / "out1.txt").read_text() == "ss1" and (drv / "ev3.txt").read_text() == "ss3!"
    assert (drv / "m3.json").read_text() == '{"k": 3}'  # a cache: false output came back too
    assert not (drv / "out2.txt").exists() and not (drv / "ev2.txt").exists()
    lock = yaml.safe_load((drv / "dvc.lock").read_text())["stages"]
    assert {"prep", "sweep@1", "sweep@3", "evaluate@1", "evaluate@3"} <= lock.keys()
    assert "sweep@2" not in lock and "evaluate@2" not in lock
    # Each worker restored what its item needs from the run-cache (prep, and for an evaluate
    # item its sweep item, pushed by another worker); it ran only its own item.
    logs = tmp_path / "driver" / ".prefpipe" / "logs"
    for item, ancestors in [("sweep@1", ["prep"]), ("evaluate@3", ["prep", "sweep@3"])]:
        log = (logs / f"{item}.log").read_text()
        assert set(re.findall(r"Running stage '([^']+)'", log)) == {item}, log
        for a in ancestors:
            assert f"Stage '{a}' is cached - skipping run" in log, log
    clones = list((nodes / "prefpipe-work").iterdir())
    assert len(clones) == 1 and clones[0].name.startswith("sweep_2-")  # kept for debugging
    assert any((remote / "runs").rglob("*"))


@pytest.mark.e2e
def test_no_shared_fs_smoke_pipeline_matches_sequential(sequential: Path, tmp_path: Path) -> None:
    """The smoke pipeline with workers in their own clones: the driver restores every item,
    and a second clone of the pushed commit gets everything from the remote, running nothing."""
    origin, remote = tmp_path / "origin.git", tmp_path / "dvc-remote"
    drv, other = tmp_path / "driver", tmp_path / "other"
    remote.mkdir()
    drv.mkdir()
    _copy_repo(drv)
    _smoke_params(drv, ["lunar"])
    _git(["init", "-q", "--bare", str(origin)], tmp_path)
    _git(["init", "-q"], drv)
    _git(["add", "-A"], drv)
    _git(["commit", "-qm", "smoke"], drv)
    _git(["remote", "add", "origin", str(origin)], drv)
    _git(["push", "-q", "origin", "HEAD:main"], drv)
    _sh(["dvc", "remote", "add", "--local", "-d", "store", str(remote)], drv)
    out = _sh(
        ["prefpipe", "repro", "--no-shared-fs", "--jobs", "2", "--workdir", str(tmp_path)], drv
    )
    n = _n_matrix(drv)
    assert f"{n} done (0 from cache), 0 failed, 0 skipped" in out, out[-2000:]
    assert f"{n} restored from the run-cache, 0 ran again here" in out
    got, want = _artifact_hashes(drv), _artifact_hashes(sequential)  # sequential: lunar too
    assert {
        k for k in want if k.startswith(("data/sweep/lunar/", "data/baseline/lunar"))
    } <= got.keys()
    assert got == {k: want[k] for k in got}
    assert not list((tmp_path / "prefpipe-work").iterdir())  # clones removed after success
    status = _sh(["dvc", "status"], drv)
    assert "up to date" in status, status
    _git(["clone", "-q", "-b", "main", str(origin), str(other)], tmp_path)
    _sh(["dvc", "remote", "add", "--local", "-d", "store", str(remote)], other)
    items = [k for k in yaml.safe_load((drv / "dvc.lock").read_text())["stages"] if "@" in k]
    items = [k for k in items if k.split("@")[0] in ("sweep", "evaluate")]
    assert len(items) == n
    again = _sh(["dvc", "repro", "--pull", *items], other)
    assert "Running stage" not in again, again[-3000:]
    got, want = _artifact_hashes(other), _artifact_hashes(sequential)
    assert {k for k in want if k.startswith("data/sweep/lunar/")} <= got.keys()
    assert got == {k: want[k] for k in got}  # the items and what they need; not the clips
