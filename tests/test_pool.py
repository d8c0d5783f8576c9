"""`prefpipe pool`: seeds of several runs as one result set, checked and reported."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from prefpipe.pool import PoolError, Source, pool
from stages.cli import build

ROOT = Path(__file__).resolve().parents[1]
# Social navigation's items of a result set of the default params at seeds 0-2 (research record:
# seeds-hopper-social), kept as test data: 3 seeds, their params and checks.
SET = ROOT / "tests" / "data" / "pool-set"
# Keys params.yaml gained after SET ran, with the value that behaves as the code did then (every
# key is required, so a set's own params.yaml fails to load once a key is added). Keys removed
# since, all at their neutral values there, are deleted from SET's params.yaml (unknown keys
# are refused too).
ADDED_SINCE_SET: dict[str, object] = {
    "queries.tail_fraction": 0.0,
    "reward_model.ending": "absorbing",
    "baseline.tail_fraction": 0.0,
    "scratch.tail_fraction": 0.0,
}


def _social_params(src: Path, dst: Path, **changes: object) -> Path:
    return _params(src, dst, tasks=["social_nav"], **changes)


def _params(src: Path, dst: Path, **changes: object) -> Path:
    """SRC's params.yaml with CHANGES (dotted keys) and ADDED_SINCE_SET, written to DST."""
    p = yaml.safe_load((src / "params.yaml").read_text())
    for dotted, value in {**ADDED_SINCE_SET, **changes}.items():
        *path, last = dotted.split(".")
        d = p
        for k in path:
            d = d[k]
        d[last] = value
    dst.write_text(yaml.safe_dump(p, sort_keys=False))
    return dst


@pytest.fixture
def two_runs(tmp_path: Path) -> tuple[Path, Path]:
    """The committed set twice, as if seeds 0-1 and seed 2 had run in two places."""
    a, b = tmp_path / "run_a", tmp_path / "run_b"
    for d in (a, b):
        shutil.copytree(SET, d, ignore=shutil.ignore_patterns("index.html"))
        _params(SET, d / "params.yaml")
    return a, b


def test_pooled_seeds_give_the_checks_of_one_run(two_runs, tmp_path: Path) -> None:
    a, b = two_runs
    params = _social_params(SET, tmp_path / "params.yaml")
    out = tmp_path / "pooled"
    m = pool(params, [Source(a, (0, 1)), Source(b, (2,))], out)
    got = json.loads((out / "metrics" / "checks.json").read_text())
    want = json.loads((SET / "metrics" / "checks.json").read_text())["social_nav"]
    # the set's checks were computed before check 6 (no_collapse) existed
    assert {k: v for k, v in got["social_nav"].items() if k in want} == want
    assert set(got) == {"social_nav"} and set(got["social_nav"]) - set(want) == {"no_collapse"}
    prov = json.loads((out / "metrics" / "pool.json").read_text())
    assert [(s["dir"], s["seeds"]) for s in prov["sources"]] == [(str(a), [0, 1]), (str(b), [2])]
    assert m["files_copied"] == prov["files_copied"] > 0
    # Only the pooled task's items, and the report names nothing missing but the media.
    assert not list(out.glob("metrics/*/hopper-*"))
    html = (out / "index.html").read_text()
    assert "social_nav" in html and str(tmp_path) not in html


def test_a_source_that_ran_other_params_is_refused(two_runs, tmp_path: Path) -> None:
    a, b = two_runs
    _social_params(b, b / "params.yaml", **{"sweep.standardize": False})
    params = _social_params(SET, tmp_path / "params.yaml")
    with pytest.raises(PoolError, match=r"run_b/params.yaml: sweep.standardize = False"):
        pool(params, [Source(a, (0, 1)), Source(b, (2,))], tmp_path / "pooled")
    assert not (tmp_path / "pooled").exists()
    # Another task's params may differ: hopper is not pooled.
    _social_params(SET, b / "params.yaml", **{"task.hopper.preference_weight": 20.0})
    pool(params, [Source(a, (0, 1)), Source(b, (2,))], tmp_path / "pooled")


@pytest.mark.parametrize(
    ("sources", "message"),
    [
        ([("a", (0, 1)), ("b", (1, 2))], r"seed 1 is given by both .*run_a and .*run_b"),
        ([("a", (0,)), ("b", (2,))], r"the sources give \[0, 2\] \(missing \[1\], extra \[\]\)"),
        ([("a", (0, 1)), ("b", (2, 7))], r"run_b/params.yaml: seeds \[0, 1, 2\] do not hold 7"),
    ],
)
def test_seeds_must_come_from_one_source_each(two_runs, tmp_path, sources, message) -> None:
    a, b = two_runs
    dirs = {"a": a, "b": b}
    params = _social_params(SET, tmp_path / "params.yaml")
    with pytest.raises(PoolError, match=message):
        pool(params, [Source(dirs[k], s) for k, s in sources], tmp_path / "pooled")


def test_a_missing_item_leaves_the_existing_set_as_it_was(two_runs, tmp_path: Path) -> None:
    a, b = two_runs
    params = _social_params(SET, tmp_path / "params.yaml")
    out = tmp_path / "pooled"
    pool(params, [Source(a, (0, 1)), Source(b, (2,))], out)
    (out / "RUN.md").write_text("how it ran")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    (b / "metrics" / "evaluate" / "social_nav-1.0-2.json").unlink()
    with pytest.raises(PoolError, match=r"exists \(pass --replace"):
        pool(params, [Source(a, (0, 1)), Source(b, (2,))], out)
    with pytest.raises(PoolError, match=r"1 item files not found: .*social_nav-1.0-2.json"):
        pool(params, [Source(a, (0, 1)), Source(b, (2,))], out, replace=True)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_the_cli_gives_one_error_for_a_bad_source(tmp_path: Path) -> None:
    params = _social_params(SET, tmp_path / "params.yaml")
    for spec, message in [
        ("reports/x", "want DIR=SEEDS"),
        (f"{SET}=0,one", "seeds '0,one' are not integers"),
        (f"{SET}=0,0", "a seed is listed twice"),
        (f"{tmp_path / 'x' / 'nowhere'}=0", "no params.yaml in it or in its parent"),
    ]:
        args = ["pool", str(tmp_path / "o"), "--source", spec, "--params", str(params)]
        r = CliRunner().invoke(build(["pool"]), args)
        assert r.exit_code == 2, r.output
        assert message in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o").exists()


def test_the_cli_composes_the_sets_params_from_a_profile(two_runs, tmp_path, monkeypatch) -> None:
    # A checkout whose params.yaml is what the set ran, with a profile of one seed less.
    a, _ = two_runs
    _params(SET, tmp_path / "params.yaml")
    (tmp_path / "profiles").mkdir()
    (tmp_path / "profiles" / "two.yaml").write_text("profile: two\nseeds: [0, 2]\n")
    monkeypatch.chdir(tmp_path)
    args = ["pool", "out", "--profile", "two", "--source", f"{a}=0,2"]
    r = CliRunner().invoke(build(["pool"]), args)
    assert r.exit_code == 0, r.output
    report = json.loads((tmp_path / "out" / "metrics" / "report.json").read_text())
    assert report["inputs_missing"] == 0
    assert yaml.safe_load((tmp_path / "out" / "params.yaml").read_text())["seeds"] == [0, 2]
    prov = json.loads((tmp_path / "out" / "metrics" / "pool.json").read_text())
    assert prov["params"] == "profiles/two.yaml over params.yaml"
    r = CliRunner().invoke(build(["pool"]), ["pool", "o2", "--profile", "nope", "--source", "x=0"])
    assert r.exit_code == 2 and "--profile nope: no profiles/nope.yaml" in r.output


def test_only_the_media_the_report_shows_are_copied(two_runs, tmp_path: Path) -> None:
    a, b = two_runs
    for d, seeds in ((a, (0, 1)), (b, (2,))):
        for s in seeds:
            for item in (
                f"evaluate/social_nav-1.0-{s}",
                f"evaluate/social_nav-0.5-{s}",
                f"evaluate_baseline/social_nav-{s}",
            ):
                f = d / "media" / f"{item}.png"
                f.parent.mkdir(parents=True, exist_ok=True)
                f.write_bytes(b"\x89PNG fake")
    out = tmp_path / "pooled"
    pool(_social_params(SET, tmp_path / "params.yaml"), [Source(a, (0, 1)), Source(b, (2,))], out)
    got = sorted(str(p.relative_to(out)) for p in (out / "media").rglob("*.png"))
    assert got == [
        "media/evaluate/social_nav-1.0-0.png",
        "media/evaluate_baseline/social_nav-0.png",
    ]


def test_replace_keeps_the_notes_beside_the_set(two_runs, tmp_path: Path) -> None:
    a, b = two_runs
    params = _social_params(SET, tmp_path / "params.yaml")
    out = tmp_path / "pooled"
    pool(params, [Source(a, (0, 1)), Source(b, (2,))], out)
    (out / "RUN.md").write_text("how it ran")
    (out / "metrics" / "stale.json").write_text("{}")  # inside the managed folders: rebuilt
    pool(params, [Source(a, (0, 1)), Source(b, (2,))], out, replace=True)
    assert (out / "RUN.md").read_text() == "how it ran"
    assert not (out / "metrics" / "stale.json").exists()


def test_partial_pools_a_set_that_kept_only_the_checks_metrics(two_runs, tmp_path: Path) -> None:
    a, b = two_runs
    params = _social_params(SET, tmp_path / "params.yaml")
    full = pool(params, [Source(a, (0, 1)), Source(b, (2,))], tmp_path / "full")
    # Source b kept only the metrics the checks read: no curves, no label or rollout metrics.
    shutil.rmtree(b / "plots")
    for stage in ("sample_rollouts", "make_queries", "label"):
        shutil.rmtree(b / "metrics" / stage)
    with pytest.raises(PoolError, match=r"item files not found: .*run_b/metrics/sample_rollouts"):
        pool(params, [Source(a, (0, 1)), Source(b, (2,))], tmp_path / "strict")
    out = tmp_path / "partial"
    m = pool(params, [Source(a, (0, 1)), Source(b, (2,))], out, partial=True)
    got = json.loads((out / "metrics" / "checks.json").read_text())
    assert got == json.loads((tmp_path / "full" / "metrics" / "checks.json").read_text())
    prov = json.loads((out / "metrics" / "pool.json").read_text())
    assert prov["partial"] is True
    assert str(b / "plots" / "sweep" / "social_nav-1.0-2.tsv") in prov["files_missing"]
    assert not any("run_a" in f for f in prov["files_missing"])
    assert m["files_copied"] < full["files_copied"]
    # What the checks read stays required.
    (b / "metrics" / "evaluate" / "social_nav-1.0-2.json").unlink()
    with pytest.raises(PoolError, match=r"1 item files not found: .*social_nav-1.0-2.json"):
        pool(params, [Source(a, (0, 1)), Source(b, (2,))], tmp_path / "p2", partial=True)
