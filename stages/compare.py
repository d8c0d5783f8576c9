"""`prefpipe compare`: the workspace's, HEAD's and its DVC experiments' summaries in 80 columns
(not a DVC stage)."""

from __future__ import annotations

from typing import Annotated

import typer

from prefpipe.compare import compare_table

app = typer.Typer()


@app.command("compare")
def main(
    num: Annotated[int, typer.Option("-n", "--num", min=1, help="commits back from HEAD")] = 1,
) -> None:
    """Per experiment and task: pi_beta's, Omega_H = 0's and 1's metric and the hypervolume;
    then the params that differ (`make repro PROFILE=<name>` makes an experiment per profile)."""
    import dvc.api

    typer.echo(compare_table(dvc.api.exp_show(num=num)), nl=False)
