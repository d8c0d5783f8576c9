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

from prefpipe.profiles import write_profile_params
from tests.conftest import ROOT

pytestmark = pytest.mark.e2e


def _sh(cmd: list[str], cwd: Path) -> str:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=1500)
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
    write_profile_params(
        repo / "params.yaml", repo / "profiles" / "smoke.yaml", repo / "params.yaml"
    )
    _sh(["git", "init", "-q"], repo)

    out = _sh(["dvc", "repro"], repo)
    stages = _sh(["dvc", "stage", "list", "--name-only"], repo).split()
    assert _ran(out) == set(stages)

    params = yaml.safe_load((repo / "params.yaml").read_text())
    tasks = params["tasks"]
    assert tasks == ["lunar", "social_nav", "hopper"]
    runs = [f"{t}-{s}" for t in tasks for s in params["seeds"]]
    items = [f"{t}-{o}-{s}" for t in tasks for o in params["omegas"] for s in params["seeds"]]
    scratch = [f"{t}-{s}" for t in params["scratch"]["tasks"] for s in params["seeds"]]
    assert scratch == ["lunar-0", "hopper-0"]  # the paper's Q3, from a random policy
    per_run = [
        "data/baseline/{r}/reward_beta.pt",
        "data/rollouts/{r}.npz",
        "data/queries/{r}.parquet",
        "data/labels/{r}/labels.parquet",
        "data/labels/{r}/rejects.csv",
        "data/reward/{r}.pt",
        "reports/recordings/baseline/{r}.rrd",
    ]
    for path in [
        *[p.format(r=r) for p in per_run for r in runs],
        *[f"data/hits/{t}/round0.csv" for t in tasks],
        "reports/index.html",
        "reports/metrics/report.json",
        *[f"reports/recordings/{i}.rrd" for i in items],
        *[f"data/scratch/{r}/reward_human.pt" for r in scratch],
        *[f"reports/plots/scratch/{r}.tsv" for r in scratch],
    ]:
        assert (repo / path).is_file(), path
    for folder in [*[f"data/baseline/{r}" for r in runs], *[f"data/sweep/{i}" for i in items]]:
        assert list((repo / folder).iterdir()), folder  # a policy folder, never empty
    for t in tasks:  # the human-study artifacts: both clips of every round-0 query
        clips = sorted((repo / "data" / "clips" / t).glob("*.mp4"))
        assert len(clips) == 2 * 10 and all(c.stat().st_size > 0 for c in clips)
        assert "crowd-form" in (repo / "data" / "hits" / t / "hit_template.html").read_text()
    metrics = list((repo / "reports" / "metrics").rglob("*.json"))
    # 6 per-run stages (baseline, rollouts, queries, label, fit, evaluate_baseline), 3 per-task
    # (render, hits, ztest), 2 matrix stages, scratch's runs, the report and what it summarises
    # (summary/, checks.json, queries.json)
    derived = ("checks.json", "queries.json")
    assert len([m for m in metrics if m.parent.name != "summary" and m.name not in derived]) == (
        6 * len(runs) + 3 * len(tasks) + 2 * len(items) + len(scratch) + 1
    )
    for m in metrics:
        assert _finite(json.loads(m.read_text())), m
    queries = json.loads((repo / "reports/metrics/queries.json").read_text())
    assert set(queries) == set(tasks) and "scratch, disagreement" in queries["lunar"]["variants"]
    fit = json.loads((repo / "reports/metrics/fit_reward/lunar-0.json").read_text())
    assert "val_accuracy" in fit and "audit_human_kendall_all" in fit

    # Nothing to do on a second run.
    assert _ran(_sh(["dvc", "repro"], repo)) == set()

    # Change one Omega: only its matrix items (one sweep, one evaluate per task) and the report.
    params["omegas"][-1] = 0.9
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    out = _sh(["dvc", "repro"], repo)
    assert _ran(out) == {f"{s}@{t}-0.9-0" for s in ("sweep", "evaluate") for t in tasks} | {
        "report"
    }
    assert list((repo / "data/sweep/lunar-0.9-0").iterdir())
    html = (repo / "reports" / "index.html").read_text()
    assert "0.9" in html
