"""Stage 6: one Omega policy, bootstrapped from pi_beta (a DVC matrix item)."""

from __future__ import annotations

from typing import Annotated

import typer

from prefpipe.pipeline import sweep_item, train_sweep_policy
from stages.common import (
    InDir,
    InFile,
    OutPath,
    ParamsOpt,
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
    omega_beta: Annotated[float, typer.Option(help="Omega_beta")],
    omega_human: Annotated[float, typer.Option(help="Omega_H (Omega_beta + Omega_H = 1)")],
    seed: Annotated[int, typer.Option()],
    baseline: InDir,
    reward: InFile,
    rollouts: InFile,
    queries: InFile,
    labels: InFile,
    out: OutPath,
    curve: OutPath,
    metrics: OutPath,
    params: ParamsOpt = "params.yaml",  # type: ignore[assignment]
) -> None:
    """PPO on Omega_beta R^_beta + Omega_H R^_H from the baseline policy; policy into OUT."""
    with stage_errors():
        p = load(params, task)
        item = sweep_item(task, omega_beta, omega_human, seed)
        run_stage(
            f"sweep@{task}-wH{omega_human}-s{seed}",
            metrics,
            train_sweep_policy,
            p,
            item,
            baseline,
            reward,
            rollouts,
            queries,
            labels,
            out,
            curve,
            progress=progress,
        )
