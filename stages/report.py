"""The report stage: the self-contained HTML report, the acceptance checks, per-task summaries."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from prefpipe.config import Params
from prefpipe.io import write_metrics
from prefpipe.report import ReportPaths, build_report

from .common import PARAMS, OutPath, ParamsOpt, load, run_stage, stage_errors

app = typer.Typer()

Pattern = Annotated[str, typer.Option(help="with {stage} and {item}")]


def _report(
    params: Params,
    paths: ReportPaths,
    out: Path,
    params_path: Path,
    checks: Path,
    summary_pattern: str,
) -> dict[str, Any]:
    result = build_report(params, paths, out, params_path)
    write_metrics(result.checks, checks)
    for task, s in result.summaries.items():
        write_metrics(s, Path(summary_pattern.format(task=task)))
    return result.metrics


@app.command("report")
def main(
    out: OutPath,
    metrics: OutPath,
    checks: Annotated[Path, typer.Option(help="the acceptance checks, per task and check")],
    summary_pattern: Annotated[str, typer.Option(help="per-task summary JSON, with {task}")],
    metrics_pattern: Pattern = "reports/metrics/{stage}/{item}.json",
    curve_pattern: Pattern = "reports/plots/{stage}/{item}.tsv",
    filmstrip_pattern: Pattern = "reports/media/{stage}/{item}.png",
    clip_pattern: Pattern = "reports/media/{stage}/{item}.mp4",
    params: ParamsOpt = PARAMS,
) -> None:
    """Writes OUT (index.html), CHECKS and one summary per task from every item in params."""
    with stage_errors():
        if "{task}" not in summary_pattern:
            raise typer.BadParameter(
                f"{summary_pattern!r} has no {{task}}", param_hint="--summary-pattern"
            )
        p = load(params)
        paths = ReportPaths(metrics_pattern, curve_pattern, filmstrip_pattern, clip_pattern)
        run_stage("report", metrics, _report, p, paths, out, params, checks, summary_pattern)
