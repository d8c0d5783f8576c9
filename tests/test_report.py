"""The report from synthetic metrics files (2 tasks x 2 Omegas x 2 seeds), its checks.json and
summaries and fronts, its offline-ness, and the filmstrip of a replayed episode."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from PIL import Image
from typer.testing import CliRunner

from prefpipe.config import load_params
from prefpipe.data import DataError
from prefpipe.filmstrip import render_filmstrip, strip_image
from prefpipe.report import ReportPaths, build_report
from prefpipe.report.plots import human_number
from prefpipe.tasks import get_task
from stages.cli import build
from tests.conftest import ROOT, smoke_config
from tests.test_clips import random_episode

TASKS, OMEGAS, SEEDS = ("lunar", "social_nav"), (0.0, 1.0), (0, 1)
SKIPPED = "reports/metrics/evaluate/social_nav-1.0-1.json"


def _write(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))


def _eval(task: str, h: float | None, seed: int) -> dict[str, Any]:
    """Omega_H = 1 raises the metric and R_p a lot, keeps outcomes; None is pi_beta."""
    g = 0.0 if h is None else h
    if task == "lunar":
        m = {"metric": 50.0 + 30 * g + seed, "success_mean": 0.95, "crash_mean": 0.05}
        m |= {"timeout_mean": 0.0, "env_return_mean": 240.0 - 10 * g + seed}
    else:
        m = {"metric": 0.37 + 0.14 * g + 0.01 * seed, "success_mean": 0.9, "collision_mean": 0.05}
        m |= {"timeout_mean": 0.05, "env_return_mean": 27.0 - g + seed}
    m |= {"oracle_return_mean": m["env_return_mean"] + 20 + 20 * g + seed, "wall_seconds": 2.0}
    m |= {"learned_baseline_return_mean": 5.0 - g, "learned_human_return_mean": 3.0 + g}
    return m


@pytest.fixture
def tree(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A repo-like folder with params and every stage's metrics, some left out on purpose."""
    monkeypatch.chdir(tmp_path)
    cfg = smoke_config()
    dicts = isinstance(cfg["omegas"][0], dict)
    cfg |= {"tasks": list(TASKS), "seeds": list(SEEDS), "profile": "synthetic"}
    cfg["omegas"] = [{"beta": 1 - h, "human": h} if dicts else h for h in OMEGAS]
    cfg["scratch"]["tasks"] = [t for t in cfg["scratch"]["tasks"] if t in TASKS]
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(cfg))
    mp = "reports/metrics/{}/{}.json"
    for t in TASKS:
        for s in SEEDS:
            i = f"{t}-{s}"
            audit = {"audit_absorbing": {"crash": -0.4, "landed": 0.2}, "audit_kendall_tau": 0.61}
            _write(Path(mp.format("fit_reward", i)), {"queries": 300, "val_accuracy": 0.8, **audit})
            rm = {"queries": 1000, "final_val_accuracy": 0.77}
            tb = {"reward": "estimated", "reward_model": rm, "wall_seconds": 100.0}
            _write(Path(mp.format("train_baseline", i)), tb)
            source = "human" if (t, s) == ("social_nav", 1) else "oracle"
            _write(Path(mp.format("label", i)), {"source": source, "human_accepted": 0})
            for st in ("sample_rollouts", "make_queries"):
                _write(Path(mp.format(st, i)), {"wall_seconds": 1.5})
            _write(Path(mp.format("evaluate_baseline", i)), _eval(t, None, s))
            for h in OMEGAS:
                _write(Path(mp.format("sweep", f"{t}-{h}-{s}")), {"wall_seconds": 50.0})
                _write(Path(mp.format("evaluate", f"{t}-{h}-{s}")), _eval(t, h, s))
        _write(Path(mp.format("ztest", t)), {"human_queries": 0})
        curve = "step\tenv_return\tmetric\n1000\t-100\t10\n200000\t150\t30\n400000\t230\t50\n"
        for s in SEEDS:
            p = Path(f"reports/plots/train_baseline/lunar-{s}.tsv")
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(curve)
    Path(SKIPPED).unlink()
    media = Path("reports/media")
    for stage, item in (("evaluate", "lunar-1.0-0"), ("evaluate_baseline", "lunar-0")):
        (media / stage).mkdir(parents=True, exist_ok=True)
        Image.new("RGB", (20, 10), (200, 10, 10)).save(media / stage / f"{item}.png")
    return tmp_path


def _run_stage(tree: Path) -> Any:
    argv = [
        "report",
        "--params",
        "params.yaml",
        "--out",
        "reports/index.html",
        "--metrics",
        "reports/metrics/report.json",
        "--checks",
        "reports/metrics/checks.json",
        "--queries",
        "reports/metrics/queries.json",
        "--summary-pattern",
        "reports/metrics/summary/{task}.json",
        "--front-pattern",
        "reports/front/{task}.tsv",
    ]
    return CliRunner().invoke(build(argv), argv)


def test_report_sections(tree: Path) -> None:
    res = _run_stage(tree)
    assert res.exit_code == 0, res.output
    html = (tree / "reports/index.html").read_text()
    # Table I: pi_beta then each Omega_H, mean, 95% interval, change vs pi_beta, paper value
    assert html.count("Table I:") == 2
    assert "π<sub>β</sub></th><th>Ω<sub>H</sub> = 0</th><th>Ω<sub>H</sub> = 1</th>" in html
    assert re.search(r"80\.5<span class=\"sub\">95% CI \[[\d.]+, [\d.]+\], 2 seeds", html)
    assert "+30.0 (+59%) vs π<sub>β</sub>" in html  # lunar metric, 80.5 vs 50.5
    assert "paper 54.6% (its baseline, Ω = (1, 0))" in html and "paper 81.6%" in html
    assert "paper 0.51" in html and "landed" in html and "collisions" in html
    assert "(1 of 2 seeds not run)" in html  # social_nav Omega_H = 1, seed 1
    # true R_p recovered from the oracle return: (R_H - R_beta) / w
    assert "true R<sub>p</sub> return" in html and "exact for the means" in html
    # Table II: social_nav seed 1 has human labels
    assert html.count("Table II:") == 1 and "Real (human labels)" in html
    assert "paper 1.39" in html
    # checks, audit, footer
    assert html.count("Acceptance checks") == 2 and 'class="pass">pass' in html
    assert "<code>audit_absorbing.crash</code>" in html and "<code>audit_kendall_tau</code>" in html
    assert "params file SHA-256" in html and "stable-baselines3" in html and "synthetic" in html
    assert re.search(r"<td>sweep</td><td>8</td><td>400\.0</td>", html)
    # figures: lunar's baseline curve drawn, social_nav's missing in its place
    assert "<svg" in html and "π_β learning curve: not run" in html
    # no recording: lunar's filmstrips stand in for its path images, social_nav has neither
    assert html.count('<img class="strip" alt="filmstrip" src="data:image/png;base64,') == 2
    assert "clip not found: <code>reports/media/evaluate/lunar-1.0-0.mp4</code>" in html
    assert (
        "recording not found: <code>reports/recordings/baseline/social_nav-0.rrd</code> (not run)"
        in html
    )
    assert SKIPPED in html  # in the task's list of inputs not run


def test_the_front_section_and_its_tsv(tree: Path) -> None:
    assert _run_stage(tree).exit_code == 0
    html = (tree / "reports/index.html").read_text()
    assert html.count("Choosing Ω") == 2 and html.count("Hypervolume of the Ω policies") == 2
    assert "Hypervolume of the Ω policies</b>: 1.569 <span>95% CI [1.498, 1.640], 2 seeds" in html
    # lunar, keep 95%: Omega_H = 1 keeps 95.8% (and 90%, 80%): 3 rows naming it
    lunar = html[html.index("Choosing Ω") : html.index("Acceptance checks")]
    assert lunar.count("<td>1.00</td>") == 3 and "95.8%" in lunar
    # pi_beta and Omega_H = 0 tie: both are non-dominated, and so is Omega_H = 1
    rows = (tree / "reports/front/lunar.tsv").read_text().splitlines()
    assert rows[0].split("\t")[:3] == ["policy", "omega_human", "baseline"]
    cells = [r.split("\t") for r in rows[1:]]
    assert [c[0] for c in cells] == ["pi_beta", "omega_h=0", "omega_h=1"]
    assert [c[8] for c in cells] == ["1", "1", "1"]
    assert float(cells[2][2]) == pytest.approx(230.5) and float(cells[2][5]) == 80.5
    # social navigation's baseline objective is success, in %
    sn = (tree / "reports/front/social_nav.tsv").read_text().splitlines()
    assert float(sn[1].split("\t")[2]) == pytest.approx(90.0)


def test_report_is_offline(tree: Path) -> None:
    assert _run_stage(tree).exit_code == 0
    html = (tree / "reports/index.html").read_text()
    assert "<script" not in html and "<link" not in html and "@import" not in html
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", html)
    assert not re.search(r"url\(\s*['\"]?(https?:)?//", html)


def test_checks_json_and_summaries(tree: Path) -> None:
    assert _run_stage(tree).exit_code == 0
    checks = json.loads((tree / "reports/metrics/checks.json").read_text())
    assert set(checks) == set(TASKS)
    lunar = checks["lunar"]
    assert lunar["effect"]["pass"] is True and lunar["effect"]["mean"] == pytest.approx(30.0)
    assert lunar["shape"]["pass"] is True and lunar["baseline_kept"]["pass"] is True
    assert lunar["preference_moved"]["pass"] is True
    assert (
        lunar["competent_baseline"]["pass"] is True
        and lunar["competent_baseline"]["queries"] == 1000
    )
    sn = checks["social_nav"]
    assert sn["effect"]["pass"] is None and "social_nav-1.0-1" in sn["effect"]["why"]
    assert sn["baseline_kept"]["pass"] is None and sn["competent_baseline"]["pass"] is True
    summary = json.loads((tree / "reports/metrics/summary/lunar.json").read_text())
    # hv per seed s: Omega_H 0 is pi_beta, (1, 1); Omega_H 1 is (1 - 10 / (240 + s),
    # 1 + 30 / (50 + s)): 1 + 0.9583 x 0.6 = 1.575 and 1 + 0.9585 x 0.5882 = 1.5638
    assert summary == {"pi_beta": 50.5, "wH0.0": 50.5, "wH1.0": 80.5, "hv": 1.57}
    metrics = json.loads((tree / "reports/metrics/report.json").read_text())
    assert metrics["inputs_missing"] >= 1 and metrics["checks_undecided"] >= 2
    assert metrics["sweep_items_drifted"] == 0  # no sweep curve in the tree: none decided
    assert metrics["audit_warnings"] == 0  # the tree's audit keys have no live_reward


def test_the_audit_warns_of_a_failure_ending_that_pays_as_much_as_living(tree: Path) -> None:
    audit = {"audit_human_live_reward": 0.04, "audit_human_absorbing_success": 0.2}
    audit |= {"audit_beta_live_reward": 0.05, "audit_beta_absorbing_crash": -0.3}
    bad = audit | {"audit_human_absorbing_crash": 0.31}  # above living: a warning
    fine = audit | {"audit_human_absorbing_crash": -0.2}
    for seed, a in ((0, bad), (1, fine)):
        _write(Path(f"reports/metrics/fit_reward/lunar-{seed}.json"), {"queries": 300, **a})
    assert _run_stage(tree).exit_code == 0
    html = (tree / "reports/index.html").read_text()
    assert html.count("a failure ending pays as much as living on") == 1
    assert "seed 0: R^_H pays +0.310 per step after a crash, at or above its +0.040" in html
    # rows in words, the warning's cell coloured (seed 0's), its neighbour not
    assert "R^<sub>H</sub> per step after a crash" in html
    assert "R^<sub>H</sub> per step while the episode lives (mean)" in html
    row = html[html.index("R^<sub>H</sub> per step after a crash") :].split("</tr>")[0]
    assert '<td class="warn">0.310</td><td>-0.200</td>' in row
    assert html.count('<td class="warn">') == 1 and "How to read it" in html
    assert "seed 1:" not in html.split("a failure ending pays")[1].split("</p>")[0]
    metrics = json.loads((tree / "reports/metrics/report.json").read_text())
    assert metrics["audit_warnings"] == 1


def test_the_drift_table_flags_a_policy_whose_return_fell_while_it_trained(tree: Path) -> None:
    rows = "".join(f"{100 * i}\t{150 if i < 20 else 150 - 2 * i}\t10\n" for i in range(50))
    flat = "".join(f"{100 * i}\t150\t10\n" for i in range(50))
    for item, body in (("lunar-1.0-0", rows), ("lunar-1.0-1", flat), ("lunar-0.0-0", flat)):
        p = Path(f"reports/plots/sweep/{item}.tsv")
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("step\tenv_return\tmetric\n" + body)
    assert _run_stage(tree).exit_code == 0
    html = (tree / "reports/index.html").read_text()
    assert html.count("Baseline objective while each Ω policy trained") == 2
    # lunar seed 0 at Omega_H = 1: last 20 episodes average 150 - 2 * 39.5 = 71 of 150
    assert '<span class="fail">71.0 / 150.0 (0.47)</span>' in html
    assert "150.0 / 150.0 (1.00)" in html and "1 item(s) drifted" in html
    metrics = json.loads((tree / "reports/metrics/report.json").read_text())
    assert metrics["sweep_items_drifted"] == 1


def test_dvc_metrics_show_of_the_summaries_fits_80_columns(tree: Path, tmp_path: Path) -> None:
    assert _run_stage(tree).exit_code == 0
    dvc = shutil.which("dvc", path=str(Path(sys.executable).parent)) or shutil.which("dvc")
    assert dvc, "dvc not installed"
    repo = tmp_path / "dvcrepo"
    (repo / "reports/metrics").mkdir(parents=True)
    shutil.copytree(tree / "reports/metrics/summary", repo / "reports/metrics/summary")
    # the third task's file, with a long name and wide values
    s = {"pi_beta": 0.987, "wH0.0": 1.02, "wH1.0": -123.0, "hv": 1.23}
    _write(repo / "reports/metrics/summary/social_nav.json", s)
    (repo / "dvc.yaml").write_text("metrics:\n  - reports/metrics/summary\n")
    subprocess.run(["git", "init", "-q"], cwd=repo, check=True)
    subprocess.run([dvc, "init", "-q"], cwd=repo, check=True)
    out = subprocess.run(
        [dvc, "metrics", "show"], cwd=repo, check=True, capture_output=True, text=True
    ).stdout
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 3 and "wH1.0" in lines[0] and "hv" in lines[0]
    assert max(len(ln) for ln in lines) <= 80, out


def test_a_corrupt_metrics_file_is_one_error_naming_it(tree: Path) -> None:
    Path("reports/metrics/fit_reward/lunar-1.json").write_text("{not json")
    res = _run_stage(tree)
    assert res.exit_code == 2 and "reports/metrics/fit_reward/lunar-1.json: not valid JSON" in (
        res.output
    )


def test_a_bad_curve_names_row_and_field(tree: Path) -> None:
    Path("reports/plots/train_baseline/lunar-0.tsv").write_text("step\tenv_return\n1\t2\n2\tx\n")
    params = load_params("params.yaml")
    with pytest.raises(DataError, match=r"lunar-0\.tsv: row 3, field 'env_return'"):
        build_report(params, ReportPaths(), Path("out.html"))


def test_tick_labels_read_as_thousands() -> None:
    assert [human_number(v) for v in (0, 950, 1500, 200000, 1.2e6, -2500)] == [
        "0",
        "950",
        "1.5k",
        "200k",
        "1.2M",
        "-2.5k",
    ]


# --- filmstrip -----------------------------------------------------------------------------


def test_strip_image_puts_frames_side_by_side() -> None:
    frames = [np.zeros((10, 20, 3), np.uint8), np.full((10, 20, 3), 9, np.uint8)]
    img = strip_image(frames, height=5)
    assert img.shape == (5, 10 + 4 + 10, 3) and (img[:, 10:14] == 255).all()


def test_render_filmstrip_replays_the_episode(tmp_path: Path) -> None:
    ep = random_episode(11, max_steps=60)
    png, mp4 = tmp_path / "s.png", tmp_path / "s.mp4"
    out = render_filmstrip(get_task("lunar"), ep, 11, None, 20, png, mp4, strip_height=40)
    n = len(ep.act)
    assert out["strip_steps"] == sorted({*range(0, n, 20), n - 1})
    img = np.asarray(Image.open(png))
    k = len(out["strip_steps"])
    assert img.shape[0] == 40 and img.shape[1] == k * 60 + (k - 1) * 4  # 600x400 frames -> 60x40
    assert mp4.stat().st_size > 1000 and mp4.read_bytes()[4:8] == b"ftyp"
    assert (out["clip_every"], out["clip_fps"]) == (2, 25.0)  # LunarLander's 50 fps, real time


def test_render_filmstrip_with_another_seed_fails(tmp_path: Path) -> None:
    ep = random_episode(11, max_steps=30)
    with pytest.raises(DataError, match="diverges"):
        render_filmstrip(
            get_task("lunar"), ep, 12, None, 10, tmp_path / "a.png", tmp_path / "a.mp4"
        )
    assert not (tmp_path / "a.png").exists()


# --- DVC's own plots page, offline ---------------------------------------------------------

TEMPLATE = ROOT / "dvc_plots" / "template.html"


def _dvc() -> str:
    dvc = shutil.which("dvc", path=str(Path(sys.executable).parent)) or shutil.which("dvc")
    assert dvc, "dvc not installed"
    return dvc


def test_dvc_plots_page_loads_vega_from_dvc_plots_only(tmp_path: Path) -> None:
    repo = tmp_path / "repo"
    (repo / "dvc_plots").mkdir(parents=True)
    shutil.copy(TEMPLATE, repo / "dvc_plots" / "template.html")
    (repo / "curve.tsv").write_text("step\tenv_return\n1000\t-50\n2000\t10\n")
    (repo / "dvc.yaml").write_text(
        "plots:\n  - curve.tsv:\n      x: step\n      y: env_return\n      title: t\n"
    )
    subprocess.run(["git", "init", "-q"], cwd=repo, check=True)
    subprocess.run([_dvc(), "init", "-q"], cwd=repo, check=True)
    subprocess.run(
        [_dvc(), "config", "plots.html_template", "../dvc_plots/template.html"],
        cwd=repo,
        check=True,
    )
    subprocess.run([_dvc(), "plots", "show"], cwd=repo, check=True, capture_output=True)
    page = (repo / "dvc_plots" / "index.html").read_text()
    assert "vegaEmbed('#curve_tsv'" in page  # DVC filled the template
    srcs = re.findall(r"""<script[^>]*\ssrc\s*=\s*["']([^"']+)""", page)
    assert srcs == [
        f"node_modules/{p}/build/{p}.min.js" for p in ("vega", "vega-lite", "vega-embed")
    ]
    assert "cdn.jsdelivr.net" not in page  # none of DVC's CDN scripts
    assert not re.search(r"https?://[^\"'\s]*\.js[\"'\s>]", page)
    pinned = json.loads((ROOT / "dvc_plots" / "package.json").read_text())["dependencies"]
    lock = json.loads((ROOT / "dvc_plots" / "package-lock.json").read_text())["packages"]
    for pkg, version in pinned.items():
        assert re.fullmatch(r"\d+\.\d+\.\d+", version), f"{pkg}: pin an exact version"
        assert lock[f"node_modules/{pkg}"]["version"] == version


def test_repo_dvc_config_uses_the_offline_template() -> None:
    res = subprocess.run(
        [_dvc(), "config", "plots.html_template"], cwd=ROOT, capture_output=True, text=True
    )
    assert res.stdout.strip() == "../dvc_plots/template.html", (
        "run: dvc config plots.html_template ../dvc_plots/template.html"
    )
    assert (ROOT / ".dvc" / res.stdout.strip()).resolve() == TEMPLATE


def test_queries_to_level_table_json_and_figures(tree: Path) -> None:
    # pi_beta's curve ends at metric 50, return 230; Omega_H = 1 ends at 90: L = 50 + 0.9 * 40 = 86
    for s in SEEDS:
        rows = "step\tenv_return\tmetric\tqueries\n" + "".join(
            f"{1000 * i}\t220\t{50 + 2 * i}\t{300 + 10 * i}\n" for i in range(21)
        )
        Path(f"reports/plots/sweep/lunar-1.0-{s}.tsv").parent.mkdir(parents=True, exist_ok=True)
        Path(f"reports/plots/sweep/lunar-1.0-{s}.tsv").write_text(rows)
        scratch = "step\tenv_return\tmetric\tqueries\n" + "".join(
            f"{1000 * i}\t{100 if s else 220}\t{5 * i}\t{100 + 50 * i}\n" for i in range(40)
        )
        Path(f"reports/plots/scratch/lunar-{s}.tsv").parent.mkdir(parents=True, exist_ok=True)
        Path(f"reports/plots/scratch/lunar-{s}.tsv").write_text(scratch)
    argv = [
        "report", "--params", "params.yaml", "--out", "reports/index.html",
        "--metrics", "reports/metrics/report.json", "--checks", "reports/metrics/checks.json",
        "--summary-pattern", "reports/metrics/summary/{task}.json",
        "--queries", "reports/metrics/queries.json",
        "--queries-variant", "other run=reports/plots/other/{item}.tsv",
    ]  # fmt: skip
    cfg = yaml.safe_load(Path("params.yaml").read_text())
    cfg["report"]["queries_window"] = 1
    Path("params.yaml").write_text(yaml.safe_dump(cfg))
    other = "step\tenv_return\tmetric\tqueries\n1\t220\t86\t150\n"
    Path("reports/plots/other").mkdir(parents=True)
    Path("reports/plots/other/lunar-1.0-0.tsv").write_text(other)  # seed 0 only
    res = CliRunner().invoke(build(argv), argv)
    assert res.exit_code == 0, res.output
    q = json.loads((tree / "reports/metrics/queries.json").read_text())
    lunar = q["lunar"]
    assert [lv["level"] for lv in lunar["levels"]] == pytest.approx([86.0, 86.0])
    boot = next(v for k, v in lunar["variants"].items() if k.startswith("bootstrapped, "))
    assert boot["per_seed"] == [480, 480] and boot["mean"] == pytest.approx(480.0)
    # scratch reaches 86 at metric 90 (episode 18, 1,000 queries) in seed 0; seed 1 keeps no
    # return (100 < 0.8 * 230): not reached, so no mean
    scratch = next(v for k, v in lunar["variants"].items() if k.startswith("scratch"))
    assert scratch["per_seed"] == [1000, None] and scratch["mean"] is None
    assert scratch["budget"] == [2050, 2050]
    assert lunar["variants"]["other run"]["per_seed"] == [150, None]
    assert set(q["social_nav"]["variants"].values()) == {None}  # no curves, no scratch run
    html = (tree / "reports/index.html").read_text()
    assert "Queries saved: labelled queries to reach L" in html
    assert "not reached (2050 used)" in html and "1 of 2" in html


def test_bad_queries_options_are_one_error(tree: Path) -> None:
    bad = (("--queries-variant", "x=a.tsv"), ("--queries-variant", "no-equals-sign"))
    for opt, value in bad:
        argv = [
            "report", "--params", "params.yaml", "--out", "reports/index.html",
            "--metrics", "reports/metrics/report.json", "--checks", "reports/metrics/checks.json",
            "--summary-pattern", "reports/metrics/summary/{task}.json", opt, value,
            "--queries", "reports/metrics/queries.json",
        ]  # fmt: skip
        res = CliRunner().invoke(build(argv), argv)
        assert res.exit_code != 0 and opt in res.output, res.output
        assert not (tree / "reports/index.html").exists()


@pytest.mark.parametrize(
    ("key", "value"), [("queries_level", 0), ("queries_keep", 1.5), ("queries_window", 0)]
)
def test_bad_queries_params_are_one_error_naming_the_key(
    tree: Path, key: str, value: float
) -> None:
    cfg = yaml.safe_load(Path("params.yaml").read_text())
    cfg["report"][key] = value
    Path("params.yaml").write_text(yaml.safe_dump(cfg))
    argv = [
        "report", "--params", "params.yaml", "--out", "reports/index.html",
        "--metrics", "reports/metrics/report.json", "--checks", "reports/metrics/checks.json",
        "--summary-pattern", "reports/metrics/summary/{task}.json",
        "--queries", "reports/metrics/queries.json",
    ]  # fmt: skip
    res = CliRunner().invoke(build(argv), argv)
    assert res.exit_code != 0 and f"report.{key}" in res.output, res.output
    assert not (tree / "reports/index.html").exists()


def test_audit_row_names_read_as_words() -> None:
    from prefpipe.report.tables import audit_row_name

    assert audit_row_name("audit_human_kendall_pi_beta") == (
        "rank agreement of R^<sub>H</sub> with the true reward, π<sub>β</sub>'s episodes"
    )
    assert audit_row_name("audit_beta_n_collision") == (
        "episodes ending in a collision (for R^<sub>β</sub>)"
    )
    assert audit_row_name("audit_human_absorbing_crash", "hopper") == (
        "R^<sub>H</sub> per step after a fall"
    )
    assert audit_row_name("audit_something_new") == "audit_something_new"


def test_table_one_names_the_outcomes_as_the_task_does() -> None:
    from prefpipe.report.tables import table_rows

    def outcome_rows(outcomes, evals):
        rows = table_rows(outcomes, "metric", "", evals)
        return [(r.key, r.name) for r in rows if r.rate]

    assert outcome_rows(get_task("hopper").outcomes, []) == [("crash_mean", "falls")]
    assert outcome_rows(get_task("lunar").outcomes, [])[0] == ("success_mean", "landed")
    # a task that names none: those of the four generic outcomes its evaluation recorded
    evals = [{"crash_mean": 0.1, "timeout_mean": 0.9, "distance_mean": 3.0}]
    assert outcome_rows({}, evals) == [("crash_mean", "crash"), ("timeout_mean", "time-out")]


def test_table_two_is_at_the_largest_omega_swept(tree: Path) -> None:
    assert _run_stage(tree).exit_code == 0
    html = (tree / "reports/index.html").read_text()
    assert "synthetic oracle at Ω<sub>H</sub> = 1</h3>" in html and "paper 1.39" in html
    params = yaml.safe_load((tree / "params.yaml").read_text())
    params["omegas"] = [0.0]  # Omega_H = 1 removed: its table is at 0, without paper values
    (tree / "params.yaml").write_text(yaml.safe_dump(params))
    res = _run_stage(tree)
    assert res.exit_code == 0, res.output
    html = (tree / "reports/index.html").read_text()
    assert "synthetic oracle at Ω<sub>H</sub> = 0</h3>" in html
    assert "Real (human labels)" in html and "paper 1.39" not in html
