"""`prefpipe pool`: several runs' items as one result set, with its report (not a DVC stage).

DVC's cache does not leave the machine it ran on; seeds run in other runs or on other
machines come together here, from their committed metrics and curves.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Annotated

import typer

from prefpipe.config import ParamsError
from prefpipe.pool import CORE_STAGES, Source, pool
from prefpipe.profiles import write_profile_params

from .common import PARAMS, ParamsOpt, stage_errors

app = typer.Typer()


@app.command("pool")
def main(
    out: Annotated[Path, typer.Argument(help="the result set folder to write")],
    source: Annotated[
        list[str],
        typer.Option(
            help="DIR=SEEDS: a result set or a run's reports/ folder, and the seeds to take "
            "from it (comma-separated); repeat for each source"
        ),
    ],
    params: ParamsOpt = PARAMS,
    profile: Annotated[
        str | None, typer.Option(help="the set's params: profiles/PROFILE.yaml over --params")
    ] = None,
    replace: Annotated[bool, typer.Option(help="rebuild OUT if it exists")] = False,
    partial: Annotated[
        bool,
        typer.Option(
            help=f"sources may lack curves and the metrics of stages other than "
            f"{', '.join(CORE_STAGES)} (listed in OUT/metrics/pool.json)"
        ),
    ] = False,
) -> None:
    """Copies each seed's items from its source into OUT and builds OUT/index.html.

    Every source must have run the set's params (all keys but profile, seeds, tasks, report and
    other tasks' sections); OUT/metrics/pool.json records which source gave which seeds.
    """
    with stage_errors(), tempfile.TemporaryDirectory() as tmp:
        sources = [Source.parse(s) for s in source]
        label = None
        if profile is not None:
            overlay = Path("profiles") / f"{profile}.yaml"
            if not overlay.is_file():
                raise ParamsError(f"--profile {profile}: no {overlay}")
            composed = Path(tmp) / "params.yaml"
            write_profile_params(params, overlay, composed)
            params, label = composed, f"{overlay} over {params}"
        m = pool(params, sources, out, replace, label, partial)
        typer.echo(
            f"{out}: {m['files_copied']} files from {len(source)} sources; checks "
            f"{m['checks_passed']} passed, {m['checks_failed']} failed, "
            f"{m['checks_undecided']} undecided; report {out / 'index.html'}",
            err=True,
        )
