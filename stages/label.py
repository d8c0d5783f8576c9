"""Stage 4 (`prefpipe label make`): oracle labels and imported human answers; and the local
labelling page (`prefpipe label serve`), which writes a CSV that the stage imports."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from prefpipe.pipeline import label_queries, load_queries
from stages.common import InDir, InFile, OutPath, ParamsOpt, TaskOpt, load, run_stage, stage_errors

app = typer.Typer()
label_app = typer.Typer(
    help="Label queries: the DVC stage (make) and the local page (serve).", no_args_is_help=True
)
app.add_typer(label_app, name="label")


@label_app.command("make")
def make(
    task: TaskOpt,
    rollouts: InFile,
    queries: InFile,
    human: InDir,
    out: OutPath,
    metrics: OutPath,
    params: ParamsOpt = "params.yaml",
) -> None:  # type: ignore[assignment]
    """Oracle labels, human answers from HUMAN/*.csv, rejects, and the labels to fit, in OUT."""
    with stage_errors():
        p = load(params, task)
        run_stage(f"label@{task}", metrics, label_queries, p, task, rollouts, queries, human, out)


@label_app.command("serve")
def serve(
    task: TaskOpt,
    round: Annotated[int, typer.Option("--round", min=0, help="round of the query table")],
    queries: Annotated[Path, typer.Option(help="query table")] = Path(
        "data/queries/{task}.parquet"
    ),
    clips: Annotated[Path, typer.Option(help="folder of the round's clips")] = Path(
        "data/clips/{task}"
    ),
    out: Annotated[Path, typer.Option(help="answers CSV (appended)")] = Path(
        "data/human/{task}/local.csv"
    ),
    host: str = "127.0.0.1",
    port: int = 8000,
) -> None:
    """Serve the labelling page on HOST:PORT; answers go to OUT as an MTurk-style CSV."""
    from prefpipe.label_server import serve as run_server

    def fill(p: Path) -> Path:
        return Path(str(p).replace("{task}", task))

    with stage_errors():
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
        typer.echo(
            f"Labelling {task} round {round}: http://{host}:{port}/  (Ctrl-C to stop); "
            f"answers -> {out_csv}",
            err=True,
        )
        run_server(task, round, load_queries(q), clips_dir, out_csv, host, port)
