"""Stages for human studies: query clips (render-queries) and MTurk HIT files (export-hits)."""

from __future__ import annotations

import typer

from prefpipe.pipeline import export_hits, render_queries
from stages.common import InFile, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("render-queries")
def render(
    task: TaskOpt,
    rollouts: InFile,
    queries: InFile,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = "params.yaml",
) -> None:  # type: ignore[assignment]
    """An mp4 per query segment of the rounds in human.render_rounds, into the folder OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(
            f"render_queries@{task}", metrics, render_queries, p, task, rollouts, queries, out
        )


@app.command("export-hits")
def hits(
    task: TaskOpt,
    queries: InFile,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = "params.yaml",
) -> None:  # type: ignore[assignment]
    """MTurk HIT input CSV per rendered round and the HIT template, into the folder OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(f"export_hits@{task}", metrics, export_hits, p, task, queries, out)
