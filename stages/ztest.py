"""Stage 9: agreement of people with the heuristic oracle, one-sided proportions Z-test."""

from __future__ import annotations

import typer

from prefpipe.pipeline.ztest import agreement

from .common import PARAMS, InDir, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("ztest")
def main(task: TaskOpt, labels: InDir, metrics: OutPath, params: ParamsOpt = PARAMS) -> None:
    """Human vs oracle agreement from the label stage's folder LABELS into METRICS."""
    with stage_errors():
        p = load(params, task)
        run_stage(f"ztest@{task}", metrics, agreement, p, task, labels)
