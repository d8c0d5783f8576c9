"""The real thing: `prefpipe repro` on the smoke pipeline in temporary copies of the repo."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from prefpipe.profiles import profile_params
from tests.repro.test_isolated import git
from tests.test_e2e import _copy_repo, _ran, _sh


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


def _clip_frames(repo: Path, rel: str) -> dict[str, bytes]:
    """Every query clip under ``rel`` decoded to raw RGB frames."""
    import imageio_ffmpeg

    return {
        p.name: b"".join(list(imageio_ffmpeg.read_frames(str(p)))[1:])
        for p in sorted((repo / rel).glob("*.mp4"))
    }


def _same_artifacts(got_repo: Path, want_repo: Path) -> None:
    """The data artifacts of ``got_repo`` are ``want_repo``'s: byte for byte, except the query
    clips, whose decoded frames must be equal (libx264 at one thread was seen writing one byte
    more into 1 of 20 smoke clips, in a worker's clone, with identical frames)."""
    got, want = _artifact_hashes(got_repo), _artifact_hashes(want_repo)
    for k in got:
        if k.startswith("data/clips/") and got[k] != want[k]:
            frames = _clip_frames(got_repo, k)
            assert frames and frames == _clip_frames(want_repo, k), k
        else:
            assert got[k] == want[k], k


def _smoke_params(repo: Path, tasks: list[str]) -> None:
    """The smoke profile for fewer tasks: what is parallel here does not depend on which tasks
    run, and every task runs through the whole pipeline in tests/test_e2e.py (keeps CI short)."""
    data = profile_params(repo / "params.yaml", repo / "profiles" / "smoke.yaml")
    data["tasks"] = tasks
    data["scratch"]["tasks"] = [t for t in data["scratch"]["tasks"] if t in tasks]
    (repo / "params.yaml").write_text(yaml.safe_dump(data, sort_keys=False))


def _n_items(repo: Path) -> int:
    """Matrix and foreach items: per task and seed train_baseline, sample_rollouts,
    make_queries, label, fit_reward and evaluate_baseline; per task, Omega and seed sweep and
    evaluate; per task of scratch.tasks and seed scratch; per task render_queries, export_hits
    and ztest."""
    p = yaml.safe_load((repo / "params.yaml").read_text())
    runs = len(p["tasks"]) * len(p["seeds"])
    per_task = 3 * len(p["tasks"])
    return (
        6 * runs
        + 2 * runs * len(p["omegas"])
        + len(p["scratch"]["tasks"]) * len(p["seeds"])
        + per_task
    )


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
    n = _n_items(repo)
    m = re.search(
        rf"{n} of {n} matrix and foreach items and (\d+) upstream stage items to run, 2 at", out
    )
    # Every stage upstream of the sweep is a matrix over task x seed now: nothing upstream is
    # left to a plain dvc repro, and two tasks' baselines, rollouts, ... run side by side; so
    # do the per-task clips, HIT files and Z-tests (only the report is left to dvc repro).
    assert m and int(m[1]) == 0, out[-2000:]
    done = n + int(m[1])
    assert f"{done} done (0 from cache), 0 failed, 0 skipped" in out, out[-2000:]
    # Each item's own output goes to .prefpipe/logs; what DVC prints here is the closing
    # dvc repro's, which has only the report left to run.
    assert _ran(out) == {"report"}, out[-2000:]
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


def _from_a_worker(repo: Path, remote: Path) -> set[str]:
    """The items of ``repo``'s dvc.lock whose outputs are those of a run-cache entry on the DVC
    remote, which only workers push after running an item: an item the driver ran again itself
    has other metrics (they hold wall times)."""
    entries = [yaml.safe_load(f.read_text()) for f in (remote / "runs").glob("*/*/*")]
    runs = {(e["cmd"], frozenset((o["path"], o["md5"]) for o in e["outs"])) for e in entries}
    lock = yaml.safe_load((repo / "dvc.lock").read_text())["stages"]
    return {
        k
        for k, v in lock.items()
        if (v["cmd"], frozenset((o["path"], o["md5"]) for o in v.get("outs", []))) in runs
    }


@pytest.mark.e2e
def test_no_shared_fs_smoke_pipeline_matches_sequential(sequential: Path, tmp_path: Path) -> None:
    """The smoke pipeline with workers in their own clones: each worker runs its own item only
    (the items it needs come from the run-cache), the driver restores every item and runs none
    again, and a second clone of the pushed commit gets everything from the remote, running
    nothing."""
    origin, remote = tmp_path / "origin.git", tmp_path / "dvc-remote"
    drv, other = tmp_path / "driver", tmp_path / "other"
    remote.mkdir()
    drv.mkdir()
    _copy_repo(drv)
    _smoke_params(drv, ["lunar"])
    git(["init", "-q", "--bare", str(origin)], tmp_path)
    git(["init", "-q"], drv)
    git(["add", "-A"], drv)
    git(["commit", "-qm", "smoke"], drv)
    git(["remote", "add", "origin", str(origin)], drv)
    git(["push", "-q", "origin", "HEAD:main"], drv)
    _sh(["dvc", "remote", "add", "--local", "-d", "store", str(remote)], drv)
    out = _sh(
        ["prefpipe", "repro", "--no-shared-fs", "--jobs", "2", "--workdir", str(tmp_path)], drv
    )
    n = _n_items(drv)
    assert f"{n} done (0 from cache), 0 failed, 0 skipped" in out, out[-2000:]
    logs = {log.name.removesuffix(".log"): log for log in (drv / ".prefpipe" / "logs").iterdir()}
    assert len(logs) == n
    for item, log in logs.items():  # a worker ran its item; what it needs came from the remote
        assert _ran(log.read_text()) == {item}, log.read_text()[-3000:]
    # The driver ran no item a worker ran: it says so, and its dvc.lock records the workers'
    # outputs (its own run would have written other metrics).
    assert f"{n} restored from the run-cache, 0 ran again here" in out, out[-3000:]
    assert "was not in the run-cache" not in out, out[-3000:]
    not_the_workers = logs.keys() - _from_a_worker(drv, remote)
    assert not not_the_workers, sorted(not_the_workers)
    got, want = _artifact_hashes(drv), _artifact_hashes(sequential)  # sequential: lunar too
    assert {
        k for k in want if k.startswith(("data/sweep/lunar-", "data/baseline/lunar-"))
    } <= got.keys()
    _same_artifacts(drv, sequential)
    assert not list((tmp_path / "prefpipe-work").iterdir())  # clones removed after success
    status = _sh(["dvc", "status"], drv)
    assert "up to date" in status, status
    git(["clone", "-q", "-b", "main", str(origin), str(other)], tmp_path)
    _sh(["dvc", "remote", "add", "--local", "-d", "store", str(remote)], other)
    again = _sh(["dvc", "repro", "--pull", *sorted(logs)], other)
    assert "Running stage" not in again, again[-3000:]
    got, want = _artifact_hashes(other), _artifact_hashes(sequential)
    assert {k for k in want if k.startswith("data/sweep/lunar-")} <= got.keys()
    _same_artifacts(other, sequential)  # the items and what they need; not the clips
