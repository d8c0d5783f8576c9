"""Stage 7: evaluate one Omega policy on fixed seeds (a DVC matrix item)."""

from __future__ import annotations

from typing import Annotated

import typer

from prefpipe.pipeline import evaluate_policy, sweep_item
from stages.common import InDir, InFile, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("evaluate")
def main(
    task: TaskOpt,
    omega_beta: Annotated[float, typer.Option()],
    omega_human: Annotated[float, typer.Option()],
    seed: Annotated[int, typer.Option()],
    policy: InDir,
    baseline: InDir,
    reward: InFile,
    metrics: OutPath,
    recording: OutPath,
    params: ParamsOpt = "params.yaml",  # type: ignore[assignment]
) -> None:
    """Metrics JSON at METRICS and a Rerun recording at RECORDING."""
    with stage_errors():
        p = load(params, task)
        item = sweep_item(task, omega_beta, omega_human, seed)
        run_stage(
            f"evaluate@{task}-wH{omega_human}-s{seed}",
            metrics,
            evaluate_policy,
            p,
            item,
            policy,
            baseline,
            reward,
            recording,
        )
