"""The report stage: the self-contained HTML report, the acceptance checks, per-task summaries."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from prefpipe.config import Params
from prefpipe.report import QueriesSpec, ReportPaths, build_report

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
    queries: Path,
    spec: QueriesSpec,
    front_pattern: str | None,
) -> dict[str, Any]:
    result = build_report(params, paths, out, params_path, spec)
    result.write(checks, queries, summary_pattern, front_pattern)
    return result.metrics


@app.command("report")
def main(
    out: OutPath,
    metrics: OutPath,
    checks: Annotated[Path, typer.Option(help="the acceptance checks, per task and check")],
    summary_pattern: Annotated[str, typer.Option(help="per-task summary JSON, with {task}")],
    queries: Annotated[
        Path, typer.Option(help="the queries-to-level table, per task and variant (JSON)")
    ],
    front_pattern: Annotated[
        str | None,
        typer.Option(help="per-task trade-off front TSV (a DVC plot), with {task}"),
    ] = None,
    queries_variant: Annotated[
        list[str] | None,
        typer.Option(
            help="NAME=PATTERN: another run's Omega_H = 1 sweep curves ({item}) in the table"
        ),
    ] = None,
    metrics_pattern: Pattern = "reports/metrics/{stage}/{item}.json",
    curve_pattern: Pattern = "reports/plots/{stage}/{item}.tsv",
    filmstrip_pattern: Pattern = "reports/media/{stage}/{item}.png",
    clip_pattern: Pattern = "reports/media/{stage}/{item}.mp4",
    recording_pattern: Annotated[
        str, typer.Option(help="evaluate's Rerun recordings, with {item}")
    ] = "reports/recordings/{item}.rrd",
    baseline_recording_pattern: Annotated[
        str, typer.Option(help="evaluate_baseline's Rerun recordings, with {item}")
    ] = "reports/recordings/baseline/{item}.rrd",
    params: ParamsOpt = PARAMS,
) -> None:
    """Writes OUT (index.html), CHECKS and one summary per task from every item in params."""
    with stage_errors():
        if "{task}" not in summary_pattern:
            raise typer.BadParameter(
                f"{summary_pattern!r} has no {{task}}", param_hint="--summary-pattern"
            )
        if front_pattern is not None and "{task}" not in front_pattern:
            raise typer.BadParameter(
                f"{front_pattern!r} has no {{task}}", param_hint="--front-pattern"
            )
        p = load(params)
        paths = ReportPaths(
            metrics_pattern,
            curve_pattern,
            filmstrip_pattern,
            clip_pattern,
            recording_pattern,
            baseline_recording_pattern,
        )
        variants: dict[str, str] = {}
        for v in queries_variant or []:
            name, sep, pattern = v.partition("=")
            if not sep or not name or "{item}" not in pattern:
                raise typer.BadParameter(
                    f"{v!r}: want NAME=PATTERN, PATTERN with {{item}}",
                    param_hint="--queries-variant",
                )
            variants[name] = pattern
        r = p.report
        spec = QueriesSpec(r.queries_level, r.queries_keep, r.queries_window, variants)
        run_stage(
            "report",
            metrics,
            _report,
            p,
            paths,
            out,
            params,
            checks,
            summary_pattern,
            queries,
            spec,
            front_pattern,
        )
