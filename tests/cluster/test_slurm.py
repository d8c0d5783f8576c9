"""``prefpipe repro --engine slurm`` through a real Slurm scheduler (``.ci/slurm.sh up``: two
slurmd of one CPU each on this host): sbatch jobs and job arrays through submitit's Slurm
executor, sacct's record of them, and a job cancelled while its item runs."""

from __future__ import annotations

import re
import shutil
import subprocess
from collections import Counter
from pathlib import Path

import pytest

from tests.cluster.conftest import (
    env,
    finish,
    item_logs,
    lock_md5s,
    objects_intact,
    same_outputs,
    smoke_copy,
    start,
    status_clean,
    unavailable,
    wait_until,
    where_ran,
    with_remotes,
)
from tests.repro.test_repro_e2e import _n_items
from tests.test_e2e import _sh

pytestmark = pytest.mark.cluster


@pytest.fixture(scope="module", autouse=True)
def slurm() -> None:
    """A Slurm cluster answers, with two nodes that take jobs."""
    if not shutil.which("sbatch"):
        unavailable("no sbatch: apt-get install slurm-wlm, then .ci/slurm.sh up")
    res = subprocess.run(
        ["sinfo", "-h", "-N", "-t", "idle,mix,alloc", "-o", "%N"], capture_output=True, text=True
    )
    if res.returncode != 0 or len(set(res.stdout.split())) < 2:
        unavailable(f"no two-node Slurm cluster (.ci/slurm.sh up): {res.stderr.strip()}")


def _jobs(logs: dict[str, str]) -> dict[str, tuple[str, str]]:
    """Item -> (Slurm job id, node) from the first line of its log."""
    out = {}
    for item, line in where_ran(logs).items():
        m = re.match(r"Slurm job (\S+), node (\S+)", line)
        assert m, f"{item} did not run as a Slurm job: {line}"
        out[item] = (m[1], m[2])
    return out


def _sacct(job_ids: list[str]) -> dict[str, tuple[str, str]]:
    """Job id -> (state, node list) as Slurm's accounting records them."""
    res = subprocess.run(
        ["sacct", "-X", "-P", "-n", "-o", "JobID,State,NodeList", *[f"-j{j}" for j in job_ids]],
        capture_output=True,
        text=True,
        check=True,
    )
    rows = [line.split("|") for line in res.stdout.splitlines() if line]
    return {r[0]: (r[1], r[2]) for r in rows}


def _check_ran_as_jobs(repo: Path, n: int) -> None:
    jobs = _jobs(item_logs(repo))
    assert len(jobs) == n
    acct = _sacct(sorted({j.split("_")[0] for j, _ in jobs.values()}))
    for item, (job, node) in jobs.items():
        assert acct.get(job) == ("COMPLETED", node), (item, job, acct.get(job))
    assert {node for _, node in jobs.values()} == {"n1", "n2"}  # both nodes ran items
    arrays = Counter(j.split("_")[0] for j, _ in jobs.values())
    assert max(arrays.values()) >= 2, arrays  # items ready together went in as one job array
    print("sacct:", " ".join(f"{i}={j}@{n}" for i, (j, n) in sorted(jobs.items())))


def test_slurm_shared_checkout_matches_sequential(sequential: Path, tmp_path: Path) -> None:
    repo = smoke_copy(tmp_path / "repo")
    _sh(["git", "init", "-q"], repo)
    out = _sh(["prefpipe", "repro", "--engine", "slurm", "--jobs", "2"], repo)
    n = _n_items(repo)
    assert f"{n} done (0 from cache), 0 failed, 0 skipped" in out, out[-3000:]
    _check_ran_as_jobs(repo, n)
    same_outputs(repo, sequential)
    status_clean(repo)


def test_slurm_no_shared_fs_matches_sequential(sequential: Path, tmp_path: Path) -> None:
    drv, _ = with_remotes(tmp_path)
    work = tmp_path / "work"
    cmd = ["prefpipe", "repro", "--engine", "slurm", "--jobs", "2", "--no-shared-fs"]
    out = _sh([*cmd, "--workdir", str(work)], drv)
    n = _n_items(drv)
    assert f"{n} done (0 from cache), 0 failed, 0 skipped" in out, out[-3000:]
    assert f"{n} restored from the run-cache, 0 ran again here" in out, out[-3000:]
    _check_ran_as_jobs(drv, n)
    assert not list((work / "prefpipe-work").iterdir())  # each job's own clone, removed
    same_outputs(drv, sequential)
    status_clean(drv)


def test_slurm_job_cancelled_mid_item(sequential: Path, tmp_path: Path) -> None:
    """scancel one sweep item's job while its stage runs (what a lost node does to a job): the
    item fails with its log, its evaluation is skipped, every other item finishes, nothing
    half-written is in the driver's cache or on the remote; a second run finishes the rest."""
    drv, remote = with_remotes(tmp_path)
    work = tmp_path / "work"
    cmd = ["prefpipe", "repro", "--engine", "slurm", "--jobs", "2", "--no-shared-fs"]
    cmd += ["--workdir", str(work)]
    live = drv / ".prefpipe" / "submitit" / "live"
    p = start(cmd, drv, tmp_path / "first.out")

    def running_sweep() -> tuple[str, str] | None:
        for f in live.glob("sweep@*.log") if live.exists() else ():
            text = f.read_text(errors="replace")
            item = f.name.removesuffix(".log")
            m = re.match(r"prefpipe: ran on Slurm job (\S+),", text)
            if m and f"Running stage '{item}'" in text:
                return item, m[1]
        return None

    victim, job = wait_until(running_sweep, 900, "a sweep item's stage to start")  # type: ignore[misc]
    subprocess.run(["scancel", job], check=True, env=env())
    rc, out = finish(p, tmp_path / "first.out")
    n = _n_items(drv)
    dependent = victim.replace("sweep@", "evaluate@", 1)
    assert rc == 1, out[-3000:]
    assert f"{n - 2} done (0 from cache), 1 failed, 1 skipped" in out, out[-3000:]
    assert re.search(rf"failed\s+{re.escape(victim)}", out), out[-3000:]
    assert re.search(rf"skipped\s+{re.escape(dependent)}", out), out[-3000:]
    log = item_logs(drv)[victim]  # its output so far, and how the job ended
    assert f"Running stage '{victim}'" in log and f"job {job} ended CANCELLED" in log, log
    assert f"--- {victim} failed; last lines of its log" in out
    assert (_sacct([job.split("_")[0]])[job][0]).startswith("CANCELLED")
    assert victim not in (drv / "dvc.lock").read_text()
    assert objects_intact(drv / ".dvc" / "cache") > 0
    assert objects_intact(remote) > 0
    second = _sh(cmd, drv)
    assert "2 of " in second and "2 done (0 from cache), 0 failed, 0 skipped" in second, second
    same_outputs(drv, sequential)
    assert set(lock_md5s(drv)) == set(lock_md5s(sequential))
    status_clean(drv)
