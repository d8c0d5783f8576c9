"""`prefpipe label serve`: the local labelling page (not a DVC stage); its answers CSV lands in
data/human/<task>/, which the label stage imports."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from prefpipe.pipeline.queries import load_queries

from .common import PARAMS, ParamsOpt, TaskOpt, load, stage_errors

group_app = typer.Typer()
"""The ``label`` group's commands from this file (stages/cli.py joins the group)."""
app = typer.Typer()
app.add_typer(group_app, name="label")


@group_app.command("serve")
def serve(
    task: TaskOpt,
    round: Annotated[int, typer.Option("--round", min=0, help="round of the query table")],
    queries: Annotated[Path, typer.Option(help="query table ({seed}: human.seed)")] = Path(
        "data/queries/{task}-{seed}.parquet"
    ),
    clips: Annotated[Path, typer.Option(help="folder of the round's clips")] = Path(
        "data/clips/{task}"
    ),
    out: Annotated[Path, typer.Option(help="answers CSV (appended)")] = Path(
        "data/human/{task}/local.csv"
    ),
    host: Annotated[str, typer.Option(help="address to bind and open")] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=0, max=65535, help="TCP port")] = 8000,
    params: ParamsOpt = PARAMS,
) -> None:
    """Serve the labelling page on HOST:PORT; answers go to OUT as an MTurk-style CSV."""
    from prefpipe.human.label_server import LabelServerError
    from prefpipe.human.label_server import serve as run_server

    with stage_errors():

        def fill(p: Path) -> Path:
            text = str(p).replace("{task}", task)
            if "{seed}" in text:  # the default paths: the run seed people label
                text = text.replace("{seed}", str(load(params, task).human.seed))
            return Path(text)

        q = fill(queries)
        if not q.exists():
            raise typer.BadParameter(
                f"{q} does not exist; run dvc repro first", param_hint="--queries"
            )
        clips_dir = fill(clips)
        if not clips_dir.is_dir():
            raise typer.BadParameter(
                f"{clips_dir}: no clips; run dvc repro (render_queries) first", param_hint="--clips"
            )
        out_csv = fill(out)
        out_csv.parent.mkdir(parents=True, exist_ok=True)
        try:
            run_server(task, round, load_queries(q), clips_dir, out_csv, host, port)
        except LabelServerError as err:  # PortInUseError: "port N on HOST is in use; ..."
            typer.secho(f"Error: {err}", err=True, fg=typer.colors.RED)
            raise typer.Exit(code=2) from None
