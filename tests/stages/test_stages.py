"""Every stage through its Typer command, chained on the smoke profile, plus bad inputs."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pandas as pd
import yaml

from tests.conftest import ROOT
from tests.stages.conftest import run


def test_each_stage_writes_its_outputs_and_metrics(pipeline: Path) -> None:
    d = pipeline
    assert (d / "baseline" / "policy.json").exists()
    assert (d / "baseline" / "reward_beta.pt").exists()
    for m in ("m_base", "m_roll", "m_q", "m_l", "m_fit"):
        wall = json.loads((d / f"{m}.json").read_text())["wall_seconds"]
        assert 0 < wall < 3600, (m, wall)  # timed, not a default of 0 or a clock read twice
    assert json.loads((d / "m_q.json").read_text())["queries"] == 20
    assert json.loads((d / "m_l.json").read_text())["labels"] == 20


def test_sweep_evaluate_report(pipeline: Path) -> None:
    d, p = pipeline, pipeline / "params.yaml"
    params = yaml.safe_load(p.read_text())
    for o in params["omegas"]:
        item = f"lunar-{o}-0"
        res = run(
            "sweep",
            "--params",
            p,
            "--task",
            "lunar",
            "--omega-human",
            o,
            "--seed",
            0,
            "--baseline",
            d / "baseline",
            "--reward",
            d / "rh.pt",
            "--reward-beta",
            d / "rb.pt",
            "--rollouts",
            d / "r.npz",
            "--queries",
            d / "q.parquet",
            "--labels",
            d / "labels" / "labels.parquet",
            "--out",
            d / "sweep" / item,
            "--curve",
            d / "plots" / "sweep" / f"{item}.tsv",
            "--metrics",
            d / "metrics" / "sweep" / f"{item}.json",
        )
        assert res.exit_code == 0, res.output
        curve = pd.read_csv(d / "plots" / "sweep" / f"{item}.tsv", sep="\t")
        used = json.loads((d / "metrics" / "sweep" / f"{item}.json").read_text())["queries"]
        assert len(curve) and curve["queries"].is_monotonic_increasing
        assert curve["queries"].max() <= used
        if o > 0:  # the label stage's queries, then the online ones as they come
            assert curve["queries"].min() > 0 and used > curve["queries"].min()
            assert used == params["sweep"]["online"]["max_queries"]  # up to sweep.online's cap
        else:
            assert (curve["queries"] == 0).all() and used == 0
        res = run(
            "evaluate",
            "--params",
            p,
            "--task",
            "lunar",
            "--omega-human",
            o,
            "--seed",
            0,
            "--policy",
            d / "sweep" / item,
            "--reward",
            d / "rh.pt",
            "--reward-beta",
            d / "rb.pt",
            "--metrics",
            d / "metrics" / "evaluate" / f"{item}.json",
            "--recording",
            d / "rec" / f"{item}.rrd",
            "--filmstrip",
            d / "media" / "evaluate" / f"{item}.png",
            "--clip",
            d / "media" / "evaluate" / f"{item}.mp4",
        )
        assert res.exit_code == 0, res.output
        ev = json.loads((d / "metrics" / "evaluate" / f"{item}.json").read_text())
        assert ev["episodes"] == 2 and ev["omega_human"] == o and ev["policy"] == "omega"
        assert (d / "rec" / f"{item}.rrd").stat().st_size > 0
        assert (d / "media" / "evaluate" / f"{item}.png").stat().st_size > 0
    res = run(  # pi_beta itself: Table I's baseline column
        "evaluate", "--params", p, "--task", "lunar", "--seed", 0,
        "--policy", d / "baseline", "--reward", d / "rh.pt", "--reward-beta", d / "rb.pt",
        "--metrics", d / "metrics" / "evaluate_baseline" / "lunar-0.json",
        "--recording", d / "rec" / "baseline" / "lunar-0.rrd",
        "--filmstrip", d / "media" / "evaluate_baseline" / "lunar-0.png",
        "--clip", d / "media" / "evaluate_baseline" / "lunar-0.mp4",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    ev = json.loads((d / "metrics" / "evaluate_baseline" / "lunar-0.json").read_text())
    assert ev["policy"] == "pi_beta" and "omega_human" not in ev
    (d / "plots" / "train_baseline").mkdir(parents=True)
    shutil.copy(d / "bc.tsv", d / "plots" / "train_baseline" / "lunar-0.tsv")
    for stage, src in (("train_baseline", "m_base"), ("fit_reward", "m_fit"), ("label", "m_l")):
        (d / "metrics" / stage).mkdir(parents=True, exist_ok=True)
        shutil.copy(d / f"{src}.json", d / "metrics" / stage / "lunar-0.json")
    res = run(
        "ztest",
        "--params",
        p,
        "--task",
        "lunar",
        "--labels",
        d / "labels",
        "--metrics",
        d / "metrics" / "ztest" / "lunar.json",
    )
    assert res.exit_code == 0, res.output
    assert json.loads((d / "metrics" / "ztest" / "lunar.json").read_text())["human_queries"] == 0
    res = run(
        "report",
        "--params",
        p,
        "--out",
        d / "index.html",
        "--metrics",
        d / "rep.json",
        "--metrics-pattern",
        f"{d}/metrics/{{stage}}/{{item}}.json",
        "--curve-pattern",
        f"{d}/plots/{{stage}}/{{item}}.tsv",
        "--filmstrip-pattern",
        f"{d}/media/{{stage}}/{{item}}.png",
        "--clip-pattern",
        f"{d}/media/{{stage}}/{{item}}.mp4",
        "--checks",
        d / "checks.json",
        "--queries",
        d / "queries.json",
        "--summary-pattern",
        f"{d}/summary/{{task}}.json",
    )
    assert res.exit_code == 0, res.output
    checks = json.loads((d / "checks.json").read_text())
    assert "lunar" in checks and (d / "summary" / "lunar.json").is_file()
    assert "lunar" in json.loads((d / "queries.json").read_text())
    html = (d / "index.html").read_text()
    assert "Table I" in html and "<svg" in html and "http" not in html.split("<svg")[0]


def test_bad_omega_is_one_clear_error(pipeline: Path) -> None:
    d = pipeline
    res = run(
        "sweep",
        "--params",
        d / "params.yaml",
        "--task",
        "lunar",
        "--omega-human",
        1.5,
        "--seed",
        0,
        "--baseline",
        d / "baseline",
        "--reward",
        d / "rh.pt",
        "--reward-beta",
        d / "rb.pt",
        "--rollouts",
        d / "r.npz",
        "--queries",
        d / "q.parquet",
        "--labels",
        d / "labels" / "labels.parquet",
        "--out",
        d / "x",
        "--curve",
        d / "x.tsv",
        "--metrics",
        d / "x.json",
    )
    assert res.exit_code == 2
    assert "--omega-human = 1.5: must be in [0, 1]" in res.output, res.output
    assert not (d / "x").exists()


def test_task_not_in_params_and_bad_params_file(pipeline: Path, tmp_path: Path) -> None:
    d = pipeline
    res = run(
        "make-queries",
        "--seed",
        0,
        "--params",
        d / "params.yaml",
        "--task",
        "hopper",
        "--rollouts",
        d / "r.npz",
        "--out",
        tmp_path / "q.parquet",
        "--metrics",
        tmp_path / "m.json",
    )
    assert res.exit_code == 2 and "--task 'hopper' is not in 'tasks'" in res.output
    bad = tmp_path / "params.yaml"
    bad.write_text((d / "params.yaml").read_text().replace("teacher: oracle", "teacher: nobody"))
    res = run(
        "label",
        "make",
        "--seed",
        0,
        "--labels-file",
        "labels.parquet",
        "--params",
        bad,
        "--task",
        "lunar",
        "--rollouts",
        d / "r.npz",
        "--queries",
        d / "q.parquet",
        "--human",
        d / "human",
        "--hits",
        d / "hits",
        "--out",
        tmp_path / "l.parquet",
        "--metrics",
        tmp_path / "m.json",
    )
    assert res.exit_code == 2 and "label.teacher = 'nobody'" in res.output
    assert not (tmp_path / "l.parquet").exists()


def test_corrupt_model_file_leaves_outputs_untouched(pipeline: Path, tmp_path: Path) -> None:
    d = pipeline
    bad = tmp_path / "rh.pt"
    bad.write_bytes(b"\x00garbage")
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "keep.txt").write_text("previous result")
    res = run(
        "sweep",
        "--params",
        d / "params.yaml",
        "--task",
        "lunar",
        "--omega-human",
        0.0,
        "--seed",
        0,
        "--baseline",
        d / "baseline",
        "--reward",
        bad,
        "--reward-beta",
        d / "rb.pt",
        "--rollouts",
        d / "r.npz",
        "--queries",
        d / "q.parquet",
        "--labels",
        d / "labels" / "labels.parquet",
        "--out",
        out,
        "--curve",
        tmp_path / "c.tsv",
        "--metrics",
        tmp_path / "m.json",
    )
    assert res.exit_code == 2 and "rh.pt: not a readable reward model" in res.output
    assert (out / "keep.txt").read_text() == "previous result"


def test_missing_input_file_fails_before_work(tmp_path: Path) -> None:
    res = run(
        "label",
        "make",
        "--seed",
        0,
        "--labels-file",
        "labels.parquet",
        "--params",
        ROOT / "params.yaml",
        "--task",
        "lunar",
        "--rollouts",
        tmp_path / "nope.npz",
        "--queries",
        tmp_path / "q.parquet",
        "--human",
        tmp_path,
        "--hits",
        tmp_path / "hits",
        "--out",
        tmp_path / "l.parquet",
        "--metrics",
        tmp_path / "m.json",
    )
    assert res.exit_code == 2 and "does not exist" in res.output


def test_human_answers_become_the_labels_and_are_compared(pipeline: Path, tmp_path: Path) -> None:
    import pandas as pd

    d = pipeline
    human = tmp_path / "human"
    human.mkdir()
    rows = [
        {
            "HITId": f"H{q}",
            "AssignmentId": f"A{q}",
            "WorkerId": "W1",
            "AssignmentStatus": "Approved",
            "WorkTimeInSeconds": 12,
            "Input.query_id": q,
            "Input.task": "lunar",
            "Input.video_left_url": "u",
            "Input.video_right_url": "v",
            "Answer.choice": "left" if q % 3 else "cant_tell",
        }
        for q in range(10)
    ]
    rows.append(dict(rows[0], AssignmentId="A-rej", AssignmentStatus="Rejected"))
    rows.append(dict(rows[1], AssignmentId="A-unk", **{"Input.query_id": 999}))
    params = yaml.safe_load((d / "params.yaml").read_text())
    params["task"]["lunar"]["label_source"] = "human"
    params["human"]["render_rounds"] = [0, 1]  # every query published: answers to 0-9 count
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    res = run(
        "export-hits",
        "--params",
        tmp_path / "params.yaml",
        "--task",
        "lunar",
        "--queries",
        d / "q.parquet",
        "--out",
        tmp_path / "hits",
        "--metrics",
        tmp_path / "m_hits.json",
    )
    assert res.exit_code == 0, res.output
    hits = pd.concat([pd.read_csv(tmp_path / "hits" / f"round{r}.csv") for r in (0, 1)])
    shown = hits.set_index("query_id")
    for r in rows:
        if r["Input.query_id"] in shown.index:
            r["Input.video_left_url"] = shown.loc[r["Input.query_id"], "video_left_url"]
            r["Input.video_right_url"] = shown.loc[r["Input.query_id"], "video_right_url"]
    pd.DataFrame(rows).to_csv(human / "Batch_1_batch_results.csv", index=False)
    out = tmp_path / "labels"
    res = run(
        "label",
        "make",
        "--seed",
        0,
        "--labels-file",
        "labels.parquet",
        "--params",
        tmp_path / "params.yaml",
        "--task",
        "lunar",
        "--rollouts",
        d / "r.npz",
        "--queries",
        d / "q.parquet",
        "--human",
        human,
        "--hits",
        tmp_path / "hits",
        "--out",
        out,
        "--metrics",
        tmp_path / "m.json",
    )
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "m.json").read_text())
    assert (m["human_rows"], m["human_accepted"], m["human_rejected"]) == (12, 10, 2)
    assert m["source"] == "human" and m["labels"] == 10
    rejects = pd.read_csv(out / "rejects.csv")
    assert len(rejects) == 2 and rejects["row"].tolist() == [12, 13]
    labels = pd.read_parquet(out / "labels.parquet")
    assert set(labels["source"]) == {"human"} and len(labels) == 10
    res = run(
        "ztest",
        "--params",
        tmp_path / "params.yaml",
        "--task",
        "lunar",
        "--labels",
        out,
        "--metrics",
        tmp_path / "z.json",
    )
    assert res.exit_code == 0, res.output
    z = json.loads((tmp_path / "z.json").read_text())
    assert z["n"] == 10 and z["cant_tell"] == 4 and z["z"] is not None
    res = run(
        "fit-reward",
        "--seed",
        0,
        "--baseline",
        d / "baseline",
        "--params",
        tmp_path / "params.yaml",
        "--task",
        "lunar",
        "--rollouts",
        d / "r.npz",
        "--queries",
        d / "q.parquet",
        "--labels",
        out / "labels.parquet",
        "--out",
        tmp_path / "rh.pt",
        "--out-beta",
        tmp_path / "rb.pt",
        "--metrics",
        tmp_path / "f.json",
    )
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "f.json").read_text())["queries"] == 10


def test_human_source_without_answers_is_one_clear_error(pipeline: Path, tmp_path: Path) -> None:
    d = pipeline
    params = yaml.safe_load((d / "params.yaml").read_text())
    params["task"]["lunar"]["label_source"] = "human"
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    res = run(
        "label",
        "make",
        "--seed",
        0,
        "--labels-file",
        "labels.parquet",
        "--params",
        tmp_path / "params.yaml",
        "--task",
        "lunar",
        "--rollouts",
        d / "r.npz",
        "--queries",
        d / "q.parquet",
        "--human",
        d / "human",
        "--hits",
        d / "hits",
        "--out",
        tmp_path / "labels",
        "--metrics",
        tmp_path / "m.json",
    )
    assert res.exit_code == 2 and "no accepted answer" in res.output
    assert not (tmp_path / "labels").exists()


def test_env_baseline_trains_no_reward_and_fit_reward_fits_beta_fresh(
    pipeline: Path, tmp_path: Path
) -> None:
    """baseline_reward env: train_baseline is plain PPO (no R^_beta, no queries), and fit_reward
    fits R^_beta from scratch on beta_refit_queries of the rollouts for the audit."""
    d = pipeline
    params = yaml.safe_load((d / "params.yaml").read_text())
    params["task"]["lunar"]["baseline_reward"] = "env"
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump(params))
    base = tmp_path / "baseline"
    res = run(
        "train-baseline",
        *("--params", p, "--task", "lunar", "--seed", 0, "--out", base),
        *("--curve", tmp_path / "bc.tsv", "--metrics", tmp_path / "m_base.json"),
    )
    assert res.exit_code == 0, res.output
    assert (base / "policy.json").exists()
    assert not (base / "reward_beta.pt").exists()
    assert not (base / "reward_fits.tsv").exists()
    m = json.loads((tmp_path / "m_base.json").read_text())
    assert m["reward"] == "env" and "reward_model" not in m
    assert m["steps"] >= params["task"]["lunar"]["baseline_steps"]
    curve = pd.read_csv(tmp_path / "bc.tsv", sep="\t")
    assert len(curve) > 0 and (curve["queries"] == 0).all()
    res = run(
        "fit-reward",
        *("--params", p, "--task", "lunar", "--seed", 0, "--rollouts", d / "r.npz"),
        *("--queries", d / "q.parquet", "--labels", d / "labels" / "labels.parquet"),
        *("--baseline", base, "--out", tmp_path / "rh.pt", "--out-beta", tmp_path / "rb.pt"),
        *("--metrics", tmp_path / "m_fit.json"),
    )
    assert res.exit_code == 0, res.output
    fit = json.loads((tmp_path / "m_fit.json").read_text())
    assert fit["beta_refit_queries"] == params["reward_model"]["beta_refit_queries"]
    assert 0.0 <= fit["beta_refit_val_accuracy"] <= 1.0
    assert math.isfinite(fit["audit_beta_live_reward"])
    assert (tmp_path / "rb.pt").stat().st_size > 0
    # the same R^_H as with the estimated baseline: its fit does not read the baseline folder
    assert (tmp_path / "rh.pt").read_bytes() == (d / "rh.pt").read_bytes()
