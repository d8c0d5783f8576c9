"""`prefpipe repro`: the pipeline with its matrix items run side by side (not a DVC stage)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Annotated, Any

import typer

from prefpipe.repro import (
    PYTHON,
    EngineMissing,
    Isolated,
    IsolatedModeError,
    Worker,
    parallel_repro,
    run_in_clone,
)

app = typer.Typer()

WORKER = Worker(
    argv=(PYTHON, "-m", "prefpipe_stages.cli", "repro-item"),
    code=("stages", "prefpipe", "pyproject.toml"),
)
"""How `prefpipe repro --no-shared-fs` starts a worker (`repro-item` below) and where the code
it runs lives (checked for uncommitted changes, as the stages' dependencies are)."""


@app.command("repro")
def main(
    targets: Annotated[
        list[str] | None, typer.Argument(help="stage items (matrix, foreach) or stage names")
    ] = None,
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", min=1, help="default: all cores")
    ] = None,
    engine: Annotated[str, typer.Option(help="local | ray | slurm")] = "local",
    address: Annotated[str | None, typer.Option(help="Ray cluster address")] = None,
    force: Annotated[
        bool, typer.Option(help="re-run the matrix and foreach items even if up to date")
    ] = False,
    no_shared_fs: Annotated[
        bool,
        typer.Option(
            "--no-shared-fs",
            help="workers clone the pushed commit and exchange data through the DVC remote's "
            "run-cache",
        ),
    ] = False,
    git_url: Annotated[
        str | None, typer.Option(help="--no-shared-fs: repo the workers clone (default: origin)")
    ] = None,
    workdir: Annotated[
        str | None,
        typer.Option(help="--no-shared-fs: where workers make their clones (default: their tmp)"),
    ] = None,
    slurm: Annotated[
        list[str] | None,
        typer.Option(
            help="--engine slurm: a submitit executor parameter NAME=VALUE, e.g. "
            "slurm_partition=cpu, timeout_min=120, mem_gb=4, slurm_array_parallelism=64"
        ),
    ] = None,
) -> None:
    """dvc repro, with the matrix and foreach stage items run in parallel on ENGINE."""
    if engine not in ("local", "ray", "slurm"):
        typer.secho(
            f"Error: --engine {engine!r}: must be local, ray or slurm",
            err=True,
            fg=typer.colors.RED,
        )
        raise typer.Exit(2)
    try:
        slurm_params = dict(_name_value(s) for s in slurm or ())
    except ValueError as err:
        typer.secho(f"Error: --slurm {err}", err=True, fg=typer.colors.RED)
        raise typer.Exit(2) from None
    try:
        out = parallel_repro(
            Path.cwd(),
            jobs,
            engine,  # type: ignore[arg-type]
            targets or (),
            address,
            say=lambda m: typer.echo(m, err=True),
            force=force,
            isolated=no_shared_fs,
            git_url=git_url,
            workdir=workdir,
            worker=WORKER,
            slurm=slurm_params,
        )
    except (EngineMissing, IsolatedModeError) as err:
        typer.secho(f"Error: {err}", err=True, fg=typer.colors.RED)
        raise typer.Exit(2) from None
    except subprocess.CalledProcessError as err:
        typer.secho(
            f"Error: {' '.join(err.cmd[2:])} failed (exit {err.returncode})\n{err.stderr or ''}",
            err=True,
            fg=typer.colors.RED,
        )
        raise typer.Exit(1) from None
    except KeyboardInterrupt:
        typer.secho("Interrupted; finished items are recorded in dvc.lock.", err=True)
        raise typer.Exit(130) from None
    typer.echo(
        f"{len(out.done)} done ({len(out.cached)} from cache), {len(out.failed)} failed, "
        f"{len(out.skipped)} skipped",
        err=True,
    )
    if no_shared_fs:
        typer.echo(
            f"{len(out.restored)} restored from the run-cache, {len(out.reran)} ran again here",
            err=True,
        )
    if out.failed:
        for item, tail in out.failed.items():
            typer.secho(
                f"--- {item} failed; last lines of its log:\n{tail}", err=True, fg=typer.colors.RED
            )
        raise typer.Exit(1)


def _name_value(text: str) -> tuple[str, Any]:
    """``NAME=VALUE``, VALUE read as JSON where it is JSON (``timeout_min=120``,
    ``slurm_setup=["source venv/bin/activate"]``), else as a string."""
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise ValueError(f"{text!r}: must be NAME=VALUE, e.g. slurm_partition=cpu")
    try:
        return name, json.loads(value)
    except ValueError:
        return name, value


@app.command("repro-item", hidden=True)
def repro_item(
    item: Annotated[str, typer.Argument(help="matrix item, e.g. sweep@lunar-omega0-0")],
    git_url: Annotated[str, typer.Option()],
    rev: Annotated[str, typer.Option()],
    remote_name: Annotated[str, typer.Option()],
    remote_url: Annotated[str, typer.Option()],
    needs: Annotated[list[str] | None, typer.Option(help="stage items restored first")] = None,
    workdir: Annotated[str | None, typer.Option()] = None,
    force: Annotated[bool, typer.Option()] = False,
) -> None:
    """One worker of `prefpipe repro --no-shared-fs`: run ITEM in a fresh clone of REV."""
    iso = Isolated(git_url, rev, remote_name, remote_url, workdir)
    try:
        run_in_clone(item, needs or [], iso, force, say=typer.echo)
    except subprocess.CalledProcessError as err:
        typer.secho(
            f"Error: {' '.join(map(str, err.cmd))} failed (exit {err.returncode})", err=True
        )
        raise typer.Exit(1) from None
