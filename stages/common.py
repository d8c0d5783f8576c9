"""What every stage command shares: the params option, clean errors, metrics with timing."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

from prefpipe.config import Params, ParamsError, load_params
from prefpipe.data import DataError
from prefpipe.io import OutputPathError, write_metrics

PARAMS = Path("params.yaml")
"""The params file DVC tracks (the default of every ``--params``)."""
ParamsOpt = Annotated[
    Path, typer.Option("--params", exists=True, dir_okay=False, help="params.yaml to read")
]
TaskOpt = Annotated[str, typer.Option("--task", help="Task name, as listed in params 'tasks'")]
SeedOpt = Annotated[
    int, typer.Option("--seed", min=0, help="Run seed, as listed in params 'seeds'")
]
InFile = Annotated[Path, typer.Option(exists=True, dir_okay=False)]
InDir = Annotated[Path, typer.Option(exists=True, file_okay=False)]
OutPath = Annotated[Path, typer.Option()]


@contextmanager
def stage_errors() -> Iterator[None]:
    """Turns a bad params value, input file or model into one message and exit code 2."""
    try:
        yield
    except (ParamsError, DataError, OutputPathError) as err:
        typer.secho(f"Error: {err}", err=True, fg=typer.colors.RED)
        raise typer.Exit(code=2) from None


def load(params_path: Path, task: str | None = None) -> Params:
    params = load_params(params_path)
    if task is not None and task not in params.tasks:
        raise ParamsError(
            f"{params_path}: --task {task!r} is not in 'tasks' ({list(params.tasks)})"
        )
    return params


def run_stage(
    name: str, metrics_path: Path, fn: Callable[..., dict[str, Any]], *args: Any, **kwargs: Any
) -> dict[str, Any]:
    """Runs a stage function, writes its metrics (with wall time), prints a one-line summary."""
    typer.echo(f"[{name}] started", err=True)
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    out["wall_seconds"] = round(time.perf_counter() - t0, 2)
    write_metrics(out, metrics_path)
    typer.echo(f"[{name}] done in {out['wall_seconds']:.1f}s -> {metrics_path}", err=True)
    sys.stderr.flush()
    return out


def progress(msg: str) -> None:
    """Progress lines for long stages: plain lines, readable on a terminal and in a CI log."""
    typer.echo(msg, err=True)
