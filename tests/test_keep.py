"""A stage that refuses its input under the real `dvc repro` leaves its previous outputs, metrics
included, byte for byte (prefpipe/keep.py): one smoke chain of one task, seed and Omega in a
temporary copy of the repo, then a bad input for each refusing stage in turn."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from prefpipe.keep import restore_previous
from prefpipe.profiles import write_profile_params
from tests.test_e2e import _copy_repo, _sh

pytestmark = pytest.mark.e2e

ITEM = "lunar-0"
OMEGA_ITEM = "lunar-1.0-0"


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The smoke chain up to evaluate@lunar-1.0-0, run by `dvc repro` and recorded in dvc.lock."""
    d = tmp_path_factory.mktemp("keep") / "repo"
    d.mkdir()
    _copy_repo(d)
    write_profile_params(d / "params.yaml", d / "profiles" / "smoke.yaml", d / "params.yaml")
    params = yaml.safe_load((d / "params.yaml").read_text())
    params.update(tasks=["lunar"], seeds=[0], omegas=[1.0])
    params["scratch"]["tasks"] = []
    (d / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    _sh(["git", "init", "-q"], d)
    _sh(["dvc", "repro", f"evaluate@{OMEGA_ITEM}"], d)
    return d


def _outputs(repo: Path, item: str) -> dict[str, bytes]:
    """Every file of the item's outputs as dvc.lock lists them (metrics included), by path."""
    outs = yaml.safe_load((repo / "dvc.lock").read_text())["stages"][item]["outs"]
    files: dict[str, bytes] = {}
    for out in outs:
        p = repo / out["path"]
        assert p.exists(), p
        for f in [p] if p.is_file() else sorted(x for x in p.rglob("*") if x.is_file()):
            files[str(f.relative_to(repo))] = f.read_bytes()
    return files


def _refused(repo: Path, item: str) -> str:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    res = subprocess.run(
        ["dvc", "repro", "--single-item", item],
        cwd=repo,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert res.returncode != 0, res.stdout + res.stderr
    return res.stdout + res.stderr


def _replace(path: Path, data: bytes) -> bytes:
    """Writes ``data`` as a new file at ``path`` (never through a link into DVC's cache)."""
    old = path.read_bytes()
    path.unlink()
    path.write_bytes(data)
    return old


@pytest.mark.parametrize(
    ("item", "bad_input", "bad", "says"),
    [
        # the stray file of the issue: the label stage refuses the whole answers folder
        (f"label@{ITEM}", "data/human/lunar/batch.csv.txt", b"HITId\n", "would not be read"),
        (f"fit_reward@{ITEM}", f"data/labels/{ITEM}/labels.parquet", b"junk", "readable table"),
        (f"sweep@{OMEGA_ITEM}", f"data/reward/{ITEM}.pt", b"junk", "readable reward model"),
        (f"evaluate@{OMEGA_ITEM}", f"data/sweep/{OMEGA_ITEM}/policy.json", b"{", "policy.json"),
    ],
)
def test_a_refusing_stage_keeps_every_previous_output(
    repo: Path, item: str, bad_input: str, bad: bytes, says: str
) -> None:
    lock = (repo / "dvc.lock").read_bytes()
    before = _outputs(repo, item)
    path = repo / bad_input
    old = _replace(path, bad) if path.exists() else None
    if old is None:
        path.write_bytes(bad)
    try:
        log = _refused(repo, item)
    finally:
        path.unlink()
        if old is not None:
            path.write_bytes(old)
    assert says in log, log
    assert "failed; its previous outputs, as dvc.lock records them:" in log
    for out in yaml.safe_load(lock)["stages"][item]["outs"]:
        # DVC removed each output before the command ran; the stage put each back
        assert f"[{item}]   {out['path']}: restored from DVC's cache" in log, log
    assert (repo / "dvc.lock").read_bytes() == lock
    assert _outputs(repo, item) == before  # every file, metrics included, byte for byte
    assert any(p.startswith("reports/metrics/") for p in before)


def test_restore_names_what_it_cannot_put_back(repo: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(repo)
    assert restore_previous("label@nowhere-9") == [
        "dvc.lock records no previous run of label@nowhere-9: there is nothing to restore"
    ]
    metrics = repo / "reports/metrics/label" / f"{ITEM}.json"
    old = _replace(metrics, b"{}")  # outside DVC: what differs from dvc.lock is put back
    assert f"reports/metrics/label/{ITEM}.json: restored from DVC's cache" in restore_previous(
        f"label@{ITEM}"
    )
    assert metrics.read_bytes() == old
    lock = yaml.safe_load((repo / "dvc.lock").read_text())
    md5 = next(
        o["md5"]
        for o in lock["stages"][f"label@{ITEM}"]["outs"]
        if o["path"] == str(metrics.relative_to(repo))
    )
    cached = repo / ".dvc/cache/files/md5" / md5[:2] / md5[2:]
    assert cached.read_bytes() == old  # the copy the successful run kept
    hidden = cached.with_name(cached.name + ".away")
    cached.rename(hidden)
    try:
        _replace(metrics, b"{}")
        said = restore_previous(f"label@{ITEM}")
        assert (
            f"reports/metrics/label/{ITEM}.json: NOT restored (its copy is not in DVC's cache)"
            in said
        )
        assert metrics.read_bytes() == b"{}"  # nothing half-written in its place
        assert f"data/labels/{ITEM}: unchanged" in said
    finally:
        hidden.rename(cached)
        _replace(metrics, old)
