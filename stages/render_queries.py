"""Stage for human studies: the query clips people watch (render-queries)."""

from __future__ import annotations

import typer

from prefpipe.pipeline.render import render_queries

from .common import PARAMS, InFile, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("render-queries")
def render(
    task: TaskOpt,
    rollouts: InFile,
    queries: InFile,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """An mp4 per query segment of the rounds in human.render_rounds, into the folder OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(
            f"render_queries@{task}", metrics, render_queries, p, task, rollouts, queries, out
        )
