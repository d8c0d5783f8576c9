"""The HTML report: Table I per task, learning curves, the Pareto view, checks and timings.

One self-contained file: plots are inline SVG (matplotlib), no script or style is fetched. Which
items it shows comes from params (tasks x omegas x seeds), never from listing folders: DVC leaves
the outputs of a removed matrix item on disk.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2
import matplotlib
import numpy as np
import pandas as pd

from prefpipe.config import Omega, Params
from prefpipe.data import DataError
from prefpipe.io import atomic_path
from prefpipe.tasks import get_task

matplotlib.use("Agg")
import matplotlib.pyplot as plt

TEMPLATE = Path(__file__).with_name("templates") / "report.html.j2"


@dataclass(frozen=True)
class ReportPaths:
    """Where the stages put their files, as patterns with ``{stage}`` and ``{item}``.

    An item is a task name for per-task stages and ``<task>/wH<Omega_H>_s<seed>`` for matrix
    stages (:func:`item_name`), as in dvc.yaml.
    """

    metrics: str = "reports/metrics/{stage}/{item}.json"
    curve: str = "reports/plots/{stage}/{item}.tsv"

    def metrics_of(self, stage: str, item: str) -> Path:
        return Path(self.metrics.format(stage=stage, item=item))

    def curve_of(self, stage: str, item: str) -> Path:
        return Path(self.curve.format(stage=stage, item=item))


def item_name(task: str, omega: Omega, seed: int) -> str:
    """Name of a sweep / evaluate matrix item in artifact paths (matches dvc.yaml)."""
    return f"{task}/wH{omega.human}_s{seed}"


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text()))
    except FileNotFoundError:
        raise DataError(f"{path}: missing; run the stage that writes it (dvc repro)") from None
    except json.JSONDecodeError as err:
        raise DataError(f"{path}: not valid JSON ({err})") from None


def _read_tsv(path: Path) -> pd.DataFrame:
    if not path.exists():
        raise DataError(f"{path}: missing; run the stage that writes it (dvc repro)")
    if path.stat().st_size == 0:
        return pd.DataFrame()
    return pd.read_csv(path, sep="\t")


def _svg(fig: Any) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    plt.close(fig)
    text = buf.getvalue()
    return text[text.index("<svg") :]


def _smooth(y: np.ndarray, n: int = 20) -> np.ndarray:
    if len(y) < 2:
        return y
    s = pd.Series(y).rolling(min(n, len(y)), min_periods=1).mean()
    return np.asarray(s.to_numpy(), dtype=float)


def _label(o: Omega) -> str:
    return f"Ω=({o.beta:g}, {o.human:g})"


def _curve_plot(curves: Mapping[str, pd.DataFrame], column: str, ylabel: str, title: str) -> str:
    fig, ax = plt.subplots(figsize=(5.2, 3.2))
    for name, df in curves.items():
        if len(df) and column in df:
            ax.plot(df["step"], _smooth(df[column].to_numpy()), label=name, lw=1.4)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if len(curves) > 1:
        ax.legend(fontsize=7)
    return _svg(fig)


def _scatter(
    points: list[dict[str, Any]], x: str, y: str, xlabel: str, ylabel: str, title: str
) -> str:
    fig, ax = plt.subplots(figsize=(4.6, 3.4))
    xs = [p[x] for p in points]
    ys = [p[y] for p in points]
    ax.scatter(
        xs,
        ys,
        c=[p["omega_human"] for p in points],
        cmap="viridis",
        vmin=0,
        vmax=1,
        s=40,
        edgecolors="k",
    )
    for p in points:
        ax.annotate(
            f"{p['omega_human']:g}",
            (p[x], p[y]),
            fontsize=7,
            xytext=(4, 4),
            textcoords="offset points",
        )
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    return _svg(fig)


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def build_report(params: Params, paths: ReportPaths, out_path: Path) -> dict[str, Any]:
    """Renders ``out_path`` from the artifacts of every item listed in ``params``."""
    tasks_ctx = []
    summary: dict[str, Any] = {}
    for task_name in params.tasks:
        task = get_task(task_name)
        rows: list[dict[str, Any]] = []
        fit_queries = int(_read_json(paths.metrics_of("fit_reward", task_name)).get("queries", 0))
        curves: dict[str, pd.DataFrame] = {}
        for omega in params.omegas:
            items = [item_name(task_name, omega, s) for s in params.seeds]
            evals = [_read_json(paths.metrics_of("evaluate", i)) for i in items]
            sweeps = [_read_json(paths.metrics_of("sweep", i)) for i in items]
            for s, e in zip(params.seeds, evals, strict=True):
                e["seed"] = s
            mean = {
                k: float(np.mean([e[k] for e in evals if e.get(k) is not None]))
                for k in evals[0]
                if isinstance(evals[0][k], int | float)
            }
            rows.append(
                {
                    "omega": omega,
                    "label": _label(omega),
                    "mean": mean,
                    "evals": evals,
                    # online items report all their queries; the others use fit_reward's
                    "queries": int(np.mean([s.get("queries") or fit_queries for s in sweeps])),
                    "timeout": mean.get("timeout_mean"),
                    "crash": mean.get("crash_mean"),
                }
            )
            curves[_label(omega)] = pd.concat(
                [_read_tsv(paths.curve_of("sweep", i)) for i in items], ignore_index=True
            ).sort_values("step")
        base_curve = _read_tsv(paths.curve_of("train_baseline", task_name))
        base_metrics = _read_json(paths.metrics_of("train_baseline", task_name))
        fit_metrics = _read_json(paths.metrics_of("fit_reward", task_name))
        label_metrics = _read_json(paths.metrics_of("label", task_name))
        ztest = _read_json(paths.metrics_of("ztest", task_name))
        points = [dict(e, omega_human=r["omega"].human) for r in rows for e in r["evals"]]
        checks = _sign_checks(rows, fit_metrics)
        plots = {
            "baseline": _curve_plot(
                {"π_β": base_curve},
                "env_return",
                "true env return",
                f"{task_name}: baseline learning curve",
            ),
            "sweep_return": _curve_plot(
                curves, "env_return", "true env return", f"{task_name}: Ω policies, env return"
            ),
            "sweep_metric": _curve_plot(
                curves, "metric", task.metric_name, f"{task_name}: Ω policies, metric"
            ),
            "pareto_learned": _scatter(
                points,
                "learned_baseline_return_mean",
                "learned_human_return_mean",
                "J of R^_β",
                "J of R^_H",
                "Pareto view (learned objectives)",
            ),
            "pareto_true": _scatter(
                points,
                "env_return_mean",
                "metric",
                "true env return",
                task.metric_name,
                "Pareto view (true return vs metric)",
            ),
        }
        tasks_ctx.append(
            {
                "name": task_name,
                "task": task,
                "rows": rows,
                "plots": plots,
                "baseline": base_metrics,
                "fit": fit_metrics,
                "checks": checks,
                "label": label_metrics,
                "ztest": ztest,
            }
        )
        summary[task_name] = {
            r["label"]: {
                "metric": r["mean"].get("metric"),
                "env_return": r["mean"].get("env_return_mean"),
            }
            for r in rows
        }
    timings = _timings(params, paths)
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATE.parent),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
    )
    env.filters["fmt"] = _fmt
    html = env.get_template(TEMPLATE.name).render(
        params=params,
        tasks=tasks_ctx,
        timings=timings,
        total_seconds=sum(t["seconds"] for t in timings),
    )
    with atomic_path(out_path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return {"tasks": summary, "total_stage_seconds": sum(t["seconds"] for t in timings)}


def _sign_checks(rows: list[dict[str, Any]], fit: Mapping[str, Any]) -> list[str]:
    """The learned-reward sign pitfall: do Omega policies stall (time out) or die early?"""
    notes = []
    zero = [r for r in rows if r["omega"].human == 0]
    base = (zero or rows)[0]["mean"]
    for r in rows:
        m = r["mean"]
        if m.get("timeout_mean", 0) > max(0.5, base.get("timeout_mean", 0) + 0.3):
            notes.append(
                f"{r['label']}: {m['timeout_mean']:.0%} of evaluation episodes hit the "
                "time limit (stalling: the learned reward may pay for living on)."
            )
        if m.get("crash_mean", 0) > max(0.5, base.get("crash_mean", 0) + 0.3):
            notes.append(
                f"{r['label']}: {m['crash_mean']:.0%} of evaluation episodes crash "
                "(the learned reward may pay for ending early)."
            )
    share = fit.get("reward_positive_share")
    if share is not None:
        absorbing = fit.get("absorbing_reward_mean")
        tail = (
            ""
            if absorbing is None
            else f"; on the absorbing states after terminal steps its mean is {absorbing:+.3f}, "
            "which PPO earns for every step left to the time limit"
        )
        notes.append(
            f"R^_H is positive on {share:.0%} of the baseline's steps (mean "
            f"{fit.get('reward_mean', float('nan')):+.3f} per step){tail}."
        )
    return notes


def _timings(params: Params, paths: ReportPaths) -> list[dict[str, Any]]:
    items: list[tuple[str, str]] = []
    for t in params.tasks:
        items += [
            (st, t)
            for st in (
                "train_baseline",
                "sample_rollouts",
                "make_queries",
                "render_queries",
                "export_hits",
                "label",
                "ztest",
                "fit_reward",
            )
        ]
        for o in params.omegas:
            for s in params.seeds:
                items += [(st, item_name(t, o, s)) for st in ("sweep", "evaluate")]
    out = []
    for stage, item in items:
        p = paths.metrics_of(stage, item)
        if p.exists():
            out.append(
                {
                    "stage": stage,
                    "item": item,
                    "seconds": float(_read_json(p).get("wall_seconds", 0.0)),
                }
            )
    return out
