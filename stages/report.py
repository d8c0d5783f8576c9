"""Stage 8: the self-contained HTML report."""

from __future__ import annotations

from typing import Annotated

import typer

from prefpipe.report import ReportPaths, build_report
from stages.common import OutPath, ParamsOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("report")
def main(
    out: OutPath,
    metrics: OutPath,
    metrics_pattern: Annotated[str, typer.Option(help="with {stage} and {item}")] = (
        "reports/metrics/{stage}/{item}.json"
    ),
    curve_pattern: Annotated[str, typer.Option(help="with {stage} and {item}")] = (
        "reports/plots/{stage}/{item}.tsv"
    ),
    params: ParamsOpt = "params.yaml",  # type: ignore[assignment]
) -> None:
    """Writes OUT (index.html) from every item listed in params."""
    with stage_errors():
        p = load(params)
        run_stage(
            "report", metrics, build_report, p, ReportPaths(metrics_pattern, curve_pattern), out
        )
