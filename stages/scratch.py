"""The paper's Q3: preference RL from a random policy, PPO on R^_H learned online."""

from __future__ import annotations

import typer

from prefpipe.config import ParamsError
from prefpipe.pipeline.scratch import train_scratch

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


@app.command("scratch")
def main(
    task: TaskOpt,
    seed: SeedOpt,
    out: OutPath,
    curve: OutPath,
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """PPO from a random policy on R^_H alone, learned online from the simulated teacher: the
    policy, reward_human.pt and reward_fits.tsv, in the folder OUT."""
    with stage_errors():
        p = load(params, task)
        if task not in p.scratch.tasks:
            listed = list(p.scratch.tasks)
            raise ParamsError(f"{params}: --task {task!r} is not in 'scratch.tasks' ({listed})")
        run_stage(
            f"scratch@{task}-{seed}",
            metrics,
            train_scratch,
            p,
            task,
            seed,
            out,
            curve,
            progress=progress,
        )
