"""The HTML report: Table I / II per task, the acceptance checks, the learned-reward audit,
learning curves and Pareto views, filmstrips and clips, and a reproducibility footer.

One self-contained file: plots are inline SVG, filmstrips and clips are data URIs, and no
script, style or font is fetched, so the page works offline and from a copied ``reports/``.
Inputs that have not run are named in place ("not run"), never replaced by a number.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2

from prefpipe.checks import run_checks
from prefpipe.config import Params
from prefpipe.io import atomic_path, write_metrics
from prefpipe.recording import Scene, read_scene
from prefpipe.report.drift import training_drift
from prefpipe.report.footer import footer, timings
from prefpipe.report.front import front_rows, task_front
from prefpipe.report.inputs import (
    ReportPaths,
    TaskInputs,
    load_task,
    omega_item,
    read_curve,
    seed_item,
)
from prefpipe.report.paths import path_images
from prefpipe.report.plots import front_plot, queries_plot, task_plots
from prefpipe.report.queries import QueriesSpec, queries_table
from prefpipe.report.tables import audit, human_seeds, summary, table_one, table_two
from prefpipe.tasks import get_task

__all__ = ["QueriesSpec", "ReportPaths", "ReportResult", "build_report"]

TEMPLATE = Path(__file__).parent.parent / "templates" / "report.html.j2"


@dataclass(frozen=True)
class ReportResult:
    """What the report stage writes besides the HTML page."""

    metrics: dict[str, Any]
    """The stage's own metrics (a few counts)."""
    checks: dict[str, dict[str, Any]]
    """task -> check name -> ``{"pass": ..., ...}`` (``reports/metrics/checks.json``)."""
    summaries: dict[str, dict[str, Any]]
    """task -> its compact summary (``reports/metrics/summary/<task>.json``)."""
    queries: dict[str, dict[str, Any] | None]
    """task -> its queries-to-level table (``reports/metrics/queries.json``; None for a task
    with no Omega_H = 1 policy)."""
    fronts: dict[str, list[dict[str, Any]]]
    """task -> its trade-off front, one row per policy (the DVC plot's TSV)."""

    def write(
        self, checks: Path, queries: Path, summary_pattern: str, front_pattern: str | None = None
    ) -> None:
        """Writes the checks, the queries table, one summary per task (``{task}`` in
        ``summary_pattern``) and, given ``front_pattern``, one front TSV per task; the metrics
        are the caller's to write."""
        write_metrics(self.checks, checks)
        write_metrics(self.queries, queries)
        for task, s in self.summaries.items():
            write_metrics(s, Path(summary_pattern.format(task=task)))
        for task, rows in self.fronts.items():
            if front_pattern is not None:
                write_front(rows, Path(front_pattern.format(task=task)))


def _data_uri(path: Path, mime: str) -> str | None:
    if not path.is_file():
        return None
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _media(params: Params, paths: ReportPaths, task: str, omegas: list[float]) -> dict[str, Any]:
    """pi_beta's and the top Omega_H policy's path images (from their recordings, at one
    scale), filmstrips and clips, from the first seed."""
    seed, top = params.seeds[0], max(omegas)
    out: list[dict[str, Any]] = []
    scenes: list[Scene] = []
    for label, stage, item in (
        ("π<sub>β</sub>", "evaluate_baseline", seed_item(task, seed)),
        (f"Ω<sub>H</sub> = {top:g}", "evaluate", omega_item(task, top, seed)),
    ):
        strip, clip = paths.filmstrip_of(stage, item), paths.clip_of(stage, item)
        rec = paths.recording_of(stage, item)
        if rec.is_file():
            scenes.append(read_scene(rec))
        out.append(
            {
                "label": label,
                "path": None,
                "recording_path": str(rec),
                "strip": _data_uri(strip, "image/png"),
                "clip": _data_uri(clip, "video/mp4"),
                "strip_path": str(strip),
                "clip_path": str(clip),
            }
        )
    images = iter(path_images(scenes) if scenes else [])
    for row in out:
        if Path(row["recording_path"]).is_file():
            img = next(images)
            row["path"] = "data:image/png;base64," + base64.b64encode(img.png).decode("ascii")
            row["path_size"] = img.size
    return {"seed": seed, "top": top, "rows": out}


FRONT_COLUMNS = (
    "policy", "omega_human", "baseline", "baseline_low", "baseline_high",
    "metric", "metric_low", "metric_high", "nondominated", "seeds",
)  # fmt: skip
"""The front TSV's columns (``baseline``: the task's baseline objective, in the report's unit;
``_low`` / ``_high``: the 95% interval over seeds, empty with one seed)."""


def write_front(rows: list[dict[str, Any]], path: Path) -> None:
    """The front of one task as a TSV, rewritten whole (atomically)."""
    lines = ["\t".join(FRONT_COLUMNS)]
    lines += ["\t".join(_tsv(r[c]) for c in FRONT_COLUMNS) for r in rows]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _tsv(v: Any) -> str:
    return repr(float(v)) if isinstance(v, float) else str(v)


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:,.{digits}f}" if abs(v) < 1e5 else f"{v:,.0f}"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {_fmt(x, digits)}" for k, x in v.items())
    if isinstance(v, list):
        return ", ".join(_fmt(x, digits) for x in v) or "none"
    return str(v)


def _queries(
    params: Params, inp: TaskInputs, spec: QueriesSpec, label: str
) -> dict[str, Any] | None:
    """The queries-to-level table and its two figures; None without an Omega_H = 1 policy."""
    if 1.0 not in inp.sweep_curves:
        return None
    selection = params.sweep.online.selection
    variants = {f"bootstrapped, {selection}": inp.sweep_curves[1.0]}
    for name, pattern in spec.variants.items():  # other runs' Omega_H = 1 sweeps
        items = [omega_item(inp.task, 1.0, s) for s in inp.seeds]
        variants[name] = [read_curve(Path(pattern.format(item=i))) for i in items]
    if inp.scratch_curves is not None:
        variants[f"scratch, {params.scratch.online.selection}"] = inp.scratch_curves
    top = next(iter(variants))
    table = queries_table(inp.seeds, inp.baseline_curves, variants, top, spec)
    levels = [lv["level"] for lv in table["levels"] if lv is not None]
    level = sum(levels) / len(levels) if levels else None
    title = f"{inp.task}: Ω_H = 1 runs" + (" against scratch" if inp.scratch_curves else "")
    ret = "episode return (env reward)"
    table["plots"] = {
        "metric": queries_plot(variants, "metric", label, title, spec.window, level),
        "env_return": queries_plot(variants, "env_return", ret, title, spec.window),
    }
    return table


def _task_context(
    params: Params, paths: ReportPaths, inp: TaskInputs, spec: QueriesSpec
) -> dict[str, Any]:
    task = get_task(inp.task)
    cfg = params.task_config(inp.task)
    w = cfg.preference_weight
    unit = task.metric_unit
    metric_label = task.metric_name + (f" ({unit})" if unit else "")
    points = [
        dict(e, omega_human=h)
        for h, es in inp.per_omega["evaluate"].items()
        for e in es
        if e is not None
    ]
    base_points = [e for e in inp.per_seed["evaluate_baseline"] if e is not None]
    human, oracle = human_seeds(inp)
    front = task_front(inp)
    front["digits"] = 1 if unit == "%" else 3
    obj = front["objective"]
    plots = task_plots(
        inp.task,
        metric_label,
        inp.baseline_curves,
        inp.sweep_curves,
        points,
        base_points,
    )
    plots["front"] = front_plot(
        front["points"],
        obj.name + (f" ({obj.unit})" if obj.unit else ""),
        metric_label,
        f"{inp.task}: the trade-off front",
        obj.scale,
    )
    return {
        "name": inp.task,
        "task": task,
        "config": cfg,
        "table1": table_one(inp, task.metric_name, unit, w, task.outcomes),
        "table2": table_two(inp, unit, w),
        "checks": run_checks(inp.metrics(w)),
        "audit": audit(inp),
        "plots": plots,
        "front": front,
        "media": _media(params, paths, inp.task, list(inp.omegas)),
        "queries": _queries(params, inp, spec, metric_label),
        "drift": training_drift(inp.seeds, inp.sweep_curves, spec.window, spec.keep),
        "seeds": list(inp.seeds),
        "per_seed": inp.per_seed,
        "ztest": inp.per_task["ztest"],
        "human_seeds": human,
        "oracle_seeds": oracle,
        "missing": inp.missing,
    }


def build_report(
    params: Params,
    paths: ReportPaths,
    out_path: Path,
    params_path: Path | None = None,
    queries: QueriesSpec | None = None,
) -> ReportResult:
    """Writes ``out_path`` from the artifacts of every item ``params`` lists.

    Args:
        params_path: the params file, hashed into the footer (None: "unknown").
        queries: the queries-to-level table's options (None: :class:`QueriesSpec`'s defaults).

    Returns:
        The stage's metrics, the checks per task and the per-task summaries, for the stage to
        write.
    """
    inputs = [load_task(params, paths, t) for t in params.tasks]
    spec = queries or QueriesSpec()
    tasks = [_task_context(params, paths, inp, spec) for inp in inputs]
    checks = {t["name"]: t["checks"] for t in tasks}
    time = timings(inputs)
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATE.parent),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
    )
    env.filters["fmt"] = _fmt
    html = env.get_template(TEMPLATE.name).render(
        params=params,
        tasks=tasks,
        timings=time,
        footer=footer(params_path, params.profile, params.seeds),
    )
    with atomic_path(out_path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    verdicts = [c["pass"] for cs in checks.values() for c in cs.values()]
    metrics = {
        "checks_passed": sum(v is True for v in verdicts),
        "checks_failed": sum(v is False for v in verdicts),
        "checks_undecided": sum(v is None for v in verdicts),
        "inputs_missing": sum(len(i.missing) for i in inputs),
        "sweep_items_drifted": sum(t["drift"]["drifted"] for t in tasks),
        "audit_warnings": sum(len(a["warnings"]) for t in tasks for a in t["audit"].values()),
        "total_stage_seconds": time["total_seconds"],
    }
    summaries = {
        inp.task: summary(inp, params.task_config(inp.task).preference_weight, t["front"])
        for inp, t in zip(inputs, tasks, strict=True)
    }
    tables = {
        t["name"]: None
        if t["queries"] is None
        else {k: v for k, v in t["queries"].items() if k != "plots"}
        for t in tasks
    }
    fronts = {t["name"]: front_rows(t["front"]) for t in tasks}
    return ReportResult(metrics, checks, summaries, tables, fronts)
