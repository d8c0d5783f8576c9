"""Stage for human studies: MTurk HIT input CSVs and the HIT template (export-hits)."""

from __future__ import annotations

import typer

from prefpipe.pipeline.hits import export_hits

from .common import PARAMS, InFile, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("export-hits")
def hits(
    task: TaskOpt,
    queries: InFile,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """MTurk HIT input CSV per rendered round and the HIT template, into the folder OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(f"export_hits@{task}", metrics, export_hits, p, task, queries, out)
