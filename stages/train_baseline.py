"""Stage 1: train the baseline policy pi_beta (PPO on R_beta or on R^_beta)."""

from __future__ import annotations

import typer

from prefpipe.pipeline import train_baseline
from stages.common import OutPath, ParamsOpt, TaskOpt, load, progress, run_stage, stage_errors

app = typer.Typer()


@app.command("train-baseline")
def main(
    task: TaskOpt, out: OutPath, curve: OutPath, metrics: OutPath, params: ParamsOpt = "params.yaml"
) -> None:  # type: ignore[assignment]
    """PPO baseline pi_beta and the tanh baseline reward R^_beta: policy.zip and reward_beta.pt
    in OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(
            f"train_baseline@{task}",
            metrics,
            train_baseline,
            p,
            task,
            out,
            curve,
            progress=progress,
        )
