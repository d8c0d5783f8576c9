"""Stage 4 (`prefpipe label make`): oracle labels and imported human answers (the local
labelling page, `prefpipe label serve`, is stages/label_serve.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from prefpipe.keep import previous_outputs_kept
from prefpipe.pipeline.labels import label_queries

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

group_app = typer.Typer()
"""The ``label`` group's commands from this file (stages/cli.py joins the group)."""
app = typer.Typer()
app.add_typer(group_app, name="label")


@group_app.command("make")
def make(
    task: TaskOpt,
    seed: SeedOpt,
    rollouts: InFile,
    queries: InFile,
    human: InDir,
    hits: Annotated[
        Path, typer.Option(file_okay=False, help="the export's HIT input CSVs (round<r>.csv)")
    ],
    out: OutPath,
    labels_file: Annotated[str, typer.Option(help="name of the labels table inside OUT")],
    metrics: OutPath,
    params: ParamsOpt = PARAMS,
) -> None:
    """Oracle labels, human answers from HUMAN/*.csv to the HITs published in HITS, rejects,
    and the labels to fit, in OUT."""
    with previous_outputs_kept([metrics], progress), stage_errors():
        p = load(params, task)
        run_stage(
            f"label@{task}-{seed}",
            metrics,
            label_queries,
            p,
            task,
            seed,
            rollouts,
            queries,
            human,
            hits,
            out,
            labels_file,
        )
