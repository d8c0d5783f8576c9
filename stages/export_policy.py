"""`prefpipe export-policy`: a pipeline policy folder as a Stable-Baselines3 zip (not a DVC stage).

The pipeline itself never loads such zips (SB3's loader unpickles code); this is for users who
want ``PPO.load`` in their own scripts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from prefpipe.policy_io import export_sb3_zip
from prefpipe.tasks import get_task
from prefpipe.training import make_venv

from .common import PARAMS, InDir, ParamsOpt, TaskOpt, load, stage_errors

app = typer.Typer()


@app.command("export-policy")
def main(
    task: TaskOpt,
    policy: InDir,
    out: Annotated[Path, typer.Option(dir_okay=False, help="the .zip to write")],
    params: ParamsOpt = PARAMS,
) -> None:
    """Writes the policy in POLICY (a baseline or sweep folder) as an SB3 zip at OUT."""
    with stage_errors():
        cfg = load(params, task).task_config(task)
        venv, _ = make_venv(get_task(task), cfg, n_envs=1)
        export_sb3_zip(policy, venv, out)
        typer.echo(f"wrote {out} (load it with stable_baselines3.PPO.load)", err=True)
