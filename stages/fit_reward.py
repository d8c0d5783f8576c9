"""Stage 5: fit the human reward model R^_H on the labels."""

from __future__ import annotations

import typer

from prefpipe.pipeline import fit_human_reward
from stages.common import InFile, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()


@app.command("fit-reward")
def main(
    task: TaskOpt,
    rollouts: InFile,
    queries: InFile,
    labels: InFile,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = "params.yaml",
) -> None:  # type: ignore[assignment]
    """Reward ensemble (torch state dict) at OUT; held-out accuracy in METRICS."""
    with stage_errors():
        p = load(params, task)
        run_stage(
            f"fit_reward@{task}", metrics, fit_human_reward, p, task, rollouts, queries, labels, out
        )
