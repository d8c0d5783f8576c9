"""Stage 5: fit the human reward model R^_H on the labels."""

from __future__ import annotations

import typer

from prefpipe.keep import previous_outputs_kept
from prefpipe.pipeline.reward import fit_human_reward

from .common import (
    PARAMS,
    InDir,
    InFile,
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


@app.command("fit-reward")
def main(
    task: TaskOpt,
    seed: SeedOpt,
    rollouts: InFile,
    queries: InFile,
    labels: InFile,
    baseline: InDir,
    out: OutPath,
    out_beta: OutPath,
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """R^_H at OUT and R^_beta as the sweep mixes it at OUT_BETA (torch state dicts); held-out
    accuracy and the learned-reward audit in METRICS."""
    with previous_outputs_kept([metrics], progress), stage_errors():
        p = load(params, task)
        run_stage(
            f"fit_reward@{task}-{seed}",
            metrics,
            fit_human_reward,
            p,
            task,
            seed,
            rollouts,
            queries,
            labels,
            baseline,
            out,
            out_beta,
        )
