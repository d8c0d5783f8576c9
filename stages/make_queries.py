"""Stage 3: uniformly random segment pairs with stable query ids, split into rounds."""

from __future__ import annotations

import typer

from prefpipe.pipeline.queries import build_queries

from .common import (
    PARAMS,
    InFile,
    OutPath,
    ParamsOpt,
    SeedOpt,
    TaskOpt,
    load,
    run_stage,
    stage_errors,
)

app = typer.Typer()


@app.command("make-queries")
def main(
    task: TaskOpt,
    seed: SeedOpt,
    rollouts: InFile,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """Query table (parquet) at OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(
            f"make_queries@{task}-{seed}", metrics, build_queries, p, task, seed, rollouts, out
        )
