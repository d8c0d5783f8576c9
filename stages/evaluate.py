"""Stage 7: evaluate one Omega policy, or pi_beta itself, on fixed seeds (a DVC matrix item)."""

from __future__ import annotations

from typing import Annotated

import typer

from prefpipe.keep import previous_outputs_kept
from prefpipe.pipeline.evaluate import evaluate_policy
from prefpipe.pipeline.items import SweepItem, sweep_item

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


@app.command("evaluate")
def main(
    task: TaskOpt,
    seed: SeedOpt,
    policy: InDir,
    reward: InFile,
    reward_beta: InFile,
    metrics: OutPath,
    recording: OutPath,
    filmstrip: OutPath,
    clip: OutPath,
    omega_human: Annotated[
        float | None, typer.Option(help="Omega_H of the policy; leave out for pi_beta itself")
    ] = None,
    params: ParamsOpt = PARAMS,
) -> None:
    """Metrics JSON at METRICS and a Rerun recording at RECORDING."""
    with previous_outputs_kept([metrics], progress), stage_errors():
        p = load(params, task)
        item = (
            SweepItem(task, None, seed)
            if omega_human is None
            else sweep_item(task, omega_human, seed)
        )
        run_stage(
            f"evaluate@{item.name}",
            metrics,
            evaluate_policy,
            p,
            item,
            policy,
            reward,
            reward_beta,
            recording,
            filmstrip,
            clip,
        )
