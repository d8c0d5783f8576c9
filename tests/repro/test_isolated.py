"""No shared filesystem: workers clone the pushed commit, data goes through the DVC remote."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from prefpipe.repro import PYTHON, Isolated, Worker, parallel_repro
from prefpipe.repro.isolated import IsolatedModeError, isolated_command, isolated_setup
from prefpipe.repro.plan import plan
from prefpipe.repro.runcache import save_run_cache
from tests.test_e2e import _sh

ROOT = Path(__file__).resolve().parents[2]

TOY = """\
stages:
  prep:
    cmd: python -c "open('prep.txt','w').write(open('src.txt').read() * 2);
      open('prep.json','w').write('{}')"
    deps: [src.txt]
    outs:
      - prep.txt
      - prep.json:
          cache: false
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
    cmd: python -c "open('ev${item.k}.txt','w').write(open('out${item.k}.txt').read() + '!');
      open('ev${item.k}.json','w').write('{}')"
    deps: ["out${item.k}.txt"]
    outs:
      - ev${item.k}.txt
      - ev${item.k}.json:
          cache: false
"""


def git(args: list[str], cwd: Path) -> str:
    return _sh(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd)


def _toy(tmp_path: Path, fail: int) -> tuple[Path, Path, Path]:
    """A bare git origin, a DVC remote directory and a driver clone of a toy pipeline whose
    sweep item ``fail`` exits 1."""
    origin, remote, drv = tmp_path / "origin.git", tmp_path / "dvc-remote", tmp_path / "driver"
    remote.mkdir()
    git(["init", "-q", "--bare", str(origin)], tmp_path)
    git(["clone", "-q", str(origin), str(drv)], tmp_path)
    (drv / "dvc.yaml").write_text(TOY)
    (drv / "src.txt").write_text("s")
    (drv / "fail.txt").write_text(str(fail))
    _sh(["dvc", "init", "-q"], drv)
    _sh(["dvc", "config", "core.analytics", "false"], drv)
    # The remote lives in config.local, which a clone does not get: the driver must pass it.
    _sh(["dvc", "remote", "add", "--local", "-d", "store", str(remote)], drv)
    git(["add", "-A"], drv)
    git(["commit", "-qm", "toy"], drv)
    git(["push", "-q", "origin", "HEAD"], drv)
    return origin, remote, drv


def test_no_shared_fs_refuses_what_workers_could_not_reproduce(tmp_path: Path) -> None:
    _, _, drv = _toy(tmp_path, fail=0)
    p = plan(drv)
    assert isolated_setup(drv, p, None, None).remote_url == str(tmp_path / "dvc-remote")
    (drv / "fail.txt").write_text("2")
    with pytest.raises(IsolatedModeError, match=r"uncommitted changes .*: fail.txt"):
        isolated_setup(drv, p, None, None)
    git(["commit", "-qam", "not pushed"], drv)
    with pytest.raises(IsolatedModeError, match=r"is not on .*origin.git: git push it first"):
        isolated_setup(drv, p, None, None)
    git(["push", "-q", "origin", "HEAD"], drv)
    (drv / "notes.txt").write_text("not a dependency")  # untracked, read by no stage: fine
    isolated_setup(drv, p, None, None)
    (drv / "lib").mkdir()  # the caller's code paths are checked like the stages' dependencies
    (drv / "lib" / "m.py").write_text("")
    with pytest.raises(IsolatedModeError, match=r"uncommitted changes .*: lib/m.py"):
        isolated_setup(drv, p, None, None, code=("lib",))
    (drv / "lib" / "m.py").unlink()
    git(["mv", "src.txt", "moved.txt"], drv)  # a staged rename: its source is a dependency
    with pytest.raises(IsolatedModeError, match=r"uncommitted changes .*src.txt"):
        isolated_setup(drv, p, None, None)
    git(["mv", "moved.txt", "src.txt"], drv)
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


def test_the_worker_command_is_the_callers() -> None:
    iso = Isolated("ssh://h/r.git", "abc123", "store", "s3://b/p", workdir="/scratch")
    worker = Worker(argv=(PYTHON, "-m", "somewhere.cli", "one-item"))
    assert isolated_command(worker, "evaluate@x", ["prep", "sweep@x"], iso, force=True) == [
        *(PYTHON, "-m", "somewhere.cli", "one-item", "evaluate@x"),
        *("--git-url", "ssh://h/r.git", "--rev", "abc123", "--remote-name", "store"),
        *("--remote-url", "s3://b/p", "--needs=prep", "--needs=sweep@x"),
        *("--workdir", "/scratch", "--force"),
    ]
    with pytest.raises(ValueError, match="argv is empty"):
        Worker(argv=())
    with pytest.raises(ValueError, match="needs worker"):
        parallel_repro(Path("/nonexistent"), isolated=True)


def test_the_library_does_not_name_the_cli_package() -> None:
    """prefpipe/ is the library; stages/ (the CLI) calls it, never the other way round."""
    for path in (ROOT / "prefpipe" / "repro").glob("*.py"):
        text = path.read_text()
        assert not re.search(r"\bstages\.|from stages\b|import stages\b", text), path


def _run_cache_items(repo: Path) -> set[str]:
    """The items of ``repo``'s dvc.lock that have an entry in its local run-cache."""
    cmds = {
        v["cmd"]: k for k, v in yaml.safe_load((repo / "dvc.lock").read_text())["stages"].items()
    }
    entries = (repo / ".dvc" / "cache" / "runs").glob("*/*/*")
    return {cmds[yaml.safe_load(f.read_text())["cmd"]] for f in entries}


def test_an_item_with_a_cache_false_output_gets_its_run_cache_entry(tmp_path: Path) -> None:
    """DVC itself records no run-cache entry for a stage with a cache: false file under outs
    (where every stage of the pipeline keeps its metrics JSON), only under metrics or plots:
    save_run_cache records one for an up-to-date item, with that file in the cache, and none
    for a stale item."""
    _, _, drv = _toy(tmp_path, fail=0)
    _sh(["dvc", "repro", "evaluate@1"], drv)
    assert _run_cache_items(drv) == {"sweep@1"}  # sweep's cache: false file is a metric
    (drv / "src.txt").write_text("changed")  # prep is stale now; evaluate@1 is not yet
    assert sorted(save_run_cache(drv, ["prep", "evaluate@1", "evaluate@2"])) == ["evaluate@1"]
    assert _run_cache_items(drv) == {"sweep@1", "evaluate@1"}
    lock = yaml.safe_load((drv / "dvc.lock").read_text())["stages"]
    (md5,) = [o["md5"] for o in lock["evaluate@1"]["outs"] if o["path"] == "ev1.json"]
    assert (drv / ".dvc" / "cache" / "files" / "md5" / md5[:2] / md5[2:]).read_text() == "{}"


def test_a_local_run_records_its_items_run_cache_entries(tmp_path: Path) -> None:
    """The local engine records a run-cache entry for every item it ran, so that undoing a
    change restores the items from the cache instead of running them again; plain dvc repro
    would have recorded none for prep and evaluate (a cache: false file under outs)."""
    _, _, drv = _toy(tmp_path, fail=0)
    out = parallel_repro(drv, jobs=2, say=lambda _: None)
    assert not out.failed
    items = {"prep", "sweep@1", "sweep@2", "sweep@3", "evaluate@1", "evaluate@2", "evaluate@3"}
    assert _run_cache_items(drv) == items
    (drv / "src.txt").write_text("changed")
    _sh(["dvc", "repro"], drv)
    (drv / "src.txt").write_text("s")  # undone: every item is in the run-cache
    log = _sh(["dvc", "repro"], drv)
    for item in items:
        assert f"Stage '{item}' is cached - skipping run" in log, (item, log)
    assert (drv / "ev1.txt").read_text() == "ss1!"
