"""The real `dvc repro` on the smoke profile in a temporary copy of the repo, then one Omega
changed: only that Omega's sweep and evaluate items and the report may run again."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT

pytestmark = pytest.mark.e2e


def _sh(cmd: list[str], cwd: Path) -> str:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, (
        f"{' '.join(cmd)} failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    )
    return res.stdout + res.stderr


def _copy_repo(dst: Path) -> None:
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for f in files:
        src = ROOT / f
        outputs = f.startswith(("data/", "reports/")) and not f.startswith("data/human/")
        if src.is_file() and not outputs and f != "dvc.lock":
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / f)


def _ran(output: str) -> set[str]:
    return set(re.findall(r"Running stage '([^']+)'", output))


def _finite(obj) -> bool:
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, float):
        return math.isfinite(obj)
    return True


def test_dvc_repro_smoke_then_one_omega_change(tmp_path: Path) -> None:
    repo = tmp_path / "repo"
    repo.mkdir()
    _copy_repo(repo)
    shutil.copy(repo / "profiles" / "smoke.yaml", repo / "params.yaml")
    _sh(["git", "init", "-q"], repo)

    out = _sh(["dvc", "repro"], repo)
    stages = _sh(["dvc", "stage", "list", "--name-only"], repo).split()
    assert _ran(out) == set(stages)

    params = yaml.safe_load((repo / "params.yaml").read_text())
    tasks = params["tasks"]
    assert tasks == ["lunar", "social_nav", "hopper"]
    items = [
        f"{t}/wH{o['human']}_s{s}" for t in tasks for o in params["omegas"] for s in params["seeds"]
    ]
    per_task = [
        "data/baseline/{t}/policy.zip",
        "data/baseline/{t}/reward_beta.pt",
        "data/rollouts/{t}.npz",
        "data/queries/{t}.parquet",
        "data/labels/{t}/labels.parquet",
        "data/labels/{t}/rejects.csv",
        "data/reward/{t}/reward_human.pt",
        "data/hits/{t}/round0.csv",
    ]
    for path in [
        *[p.format(t=t) for p in per_task for t in tasks],
        "reports/index.html",
        "reports/metrics/report.json",
        *[f"data/sweep/{i}/policy.zip" for i in items],
        *[f"reports/recordings/{i}.rrd" for i in items],
    ]:
        assert (repo / path).is_file(), path
    for t in tasks:  # the human-study artifacts: both clips of every round-0 query
        clips = sorted((repo / "data" / "clips" / t).glob("*.mp4"))
        assert len(clips) == 2 * 10 and all(c.stat().st_size > 0 for c in clips)
        assert "crowd-form" in (repo / "data" / "hits" / t / "hit_template.html").read_text()
    metrics = list((repo / "reports" / "metrics").rglob("*.json"))
    # 8 per-task stages, 2 matrix stages, the report
    assert len(metrics) == 8 * len(tasks) + 2 * len(items) + 1
    for m in metrics:
        assert _finite(json.loads(m.read_text())), m
    shown = _sh(["dvc", "metrics", "show", "--json"], repo)
    assert "val_accuracy" in shown and "env_return_mean" in shown

    # Nothing to do on a second run.
    assert _ran(_sh(["dvc", "repro"], repo)) == set()

    # Change one Omega: only its matrix items (one sweep, one evaluate per task) and the report.
    text = (repo / "params.yaml").read_text()
    new = text.replace("{beta: 0.0, human: 1.0}", "{beta: 0.1, human: 0.9}")
    assert new != text
    (repo / "params.yaml").write_text(new)
    out = _sh(["dvc", "repro"], repo)
    assert _ran(out) == {f"{s}@{t}-omega1-0" for s in ("sweep", "evaluate") for t in tasks} | {
        "report"
    }
    assert (repo / "data/sweep/lunar/wH0.9_s0/policy.zip").is_file()
    html = (repo / "reports" / "index.html").read_text()
    assert "0.9" in html and "Ω=(0.1, 0.9)" in html
