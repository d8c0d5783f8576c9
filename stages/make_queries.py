"""Stage 3: uniformly random segment pairs with stable query ids, split into rounds."""

from __future__ import annotations

import typer

from prefpipe.pipeline import build_queries
from stages.common import InFile, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("make-queries")
def main(
    task: TaskOpt,
    rollouts: InFile,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = "params.yaml",
) -> None:  # type: ignore[assignment]
    """Query table (parquet) at OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(f"make_queries@{task}", metrics, build_queries, p, task, rollouts, out)
