"""Stage 6: one Omega policy, bootstrapped from pi_beta (a DVC matrix item)."""

from __future__ import annotations

from typing import Annotated

import typer

from prefpipe.keep import previous_outputs_kept
from prefpipe.pipeline.items import sweep_item
from prefpipe.pipeline.sweep import train_sweep_policy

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


@app.command("sweep")
def main(
    task: TaskOpt,
    omega_human: Annotated[float, typer.Option(help="Omega_H; Omega_beta = 1 - Omega_H")],
    seed: SeedOpt,
    baseline: InDir,
    reward: InFile,
    reward_beta: InFile,
    rollouts: InFile,
    queries: InFile,
    labels: InFile,
    out: OutPath,
    curve: OutPath,
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """PPO on Omega_beta R_beta + Omega_H R^_H from the baseline policy; policy into OUT.

    R_beta is the reward the baseline policy trained on: the env reward, or R^_beta (REWARD_BETA)
    with task.<name>.baseline_reward: estimated."""
    with previous_outputs_kept([metrics, curve], progress), stage_errors():
        p = load(params, task)
        item = sweep_item(task, omega_human, seed)
        run_stage(
            f"sweep@{item.name}",
            metrics,
            train_sweep_policy,
            p,
            item,
            baseline,
            reward,
            reward_beta,
            rollouts,
            queries,
            labels,
            out,
            curve,
            progress=progress,
        )
