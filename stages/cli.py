"""The ``prefpipe`` command: every stage as a subcommand."""

from __future__ import annotations

import typer

from stages import (
    evaluate,
    fit_reward,
    label,
    make_queries,
    render_queries,
    report,
    repro,
    sample_rollouts,
    sweep,
    train_baseline,
    ztest,
)

app = typer.Typer(
    help="prefpipe: human preferences on top of a baseline reward (DVC stages).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
for module in (
    train_baseline,
    sample_rollouts,
    make_queries,
    render_queries,
    label,
    fit_reward,
    sweep,
    evaluate,
    report,
    repro,
    ztest,
):
    app.registered_commands += module.app.registered_commands
    app.registered_groups += module.app.registered_groups

if __name__ == "__main__":
    app()
