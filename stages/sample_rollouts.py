"""Stage 2: roll out pi_beta and store the steps with the task's features."""

from __future__ import annotations

import typer

from prefpipe.pipeline.rollouts import sample_rollouts

from .common import PARAMS, InDir, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("sample-rollouts")
def main(
    task: TaskOpt,
    baseline: InDir,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """Episodes of the baseline policy in BASELINE, saved as an npz at OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(
            f"sample_rollouts@{baseline.name}",
            metrics,
            sample_rollouts,
            p,
            task,
            baseline,
            out,
        )
