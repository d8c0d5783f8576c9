"""Stage 1: train the baseline policy pi_beta (PPO on R_beta or on R^_beta)."""

from __future__ import annotations

import typer

from prefpipe.pipeline.baseline import train_baseline

from .common import (
    PARAMS,
    OutPath,
    ParamsOpt,
    SeedOpt,
    TaskOpt,
    load,
    progress,
    run_stage,
    stage_errors,
)

app = typer.Typer()


@app.command("train-baseline")
def main(
    task: TaskOpt,
    seed: SeedOpt,
    out: OutPath,
    curve: OutPath,
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """PPO baseline pi_beta and the tanh baseline reward R^_beta (reward_beta.pt), in the folder
    OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(
            f"train_baseline@{task}-{seed}",
            metrics,
            train_baseline,
            p,
            task,
            seed,
            out,
            curve,
            progress=progress,
        )
