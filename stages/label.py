"""Stage 4: label the queries (synthetic oracle)."""

from __future__ import annotations

import typer

from prefpipe.pipeline import label_queries
from stages.common import InFile, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("label")
def main(
    task: TaskOpt,
    rollouts: InFile,
    queries: InFile,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = "params.yaml",
) -> None:  # type: ignore[assignment]
    """Label table (parquet) at OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(f"label@{task}", metrics, label_queries, p, task, rollouts, queries, out)
