"""The ``prefpipe`` command: every stage as a subcommand.

A subcommand imports only its own stage file (and so only the prefpipe modules that stage
runs), so each dvc.yaml stage depends exactly on the code it lists (tests/test_dvc_deps.py);
``prefpipe --help`` loads them all.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from importlib import import_module

import typer

COMMANDS = {
    "train-baseline": "train_baseline",
    "sample-rollouts": "sample_rollouts",
    "make-queries": "make_queries",
    "render-queries": "render_queries",
    "export-hits": "export_hits",
    "label make": "label",
    "label serve": "label_serve",
    "fit-reward": "fit_reward",
    "sweep": "sweep",
    "scratch": "scratch",
    "evaluate": "evaluate",
    "ztest": "ztest",
    "report": "report",
    "export-policy": "export_policy",
    "pool": "pool",
    "compare": "compare",
    "repro": "repro",
    "repro-item": "repro",
}
"""Subcommand -> the module under stages/ that defines it."""

GROUPS = {"label": "Label queries: the DVC stage (make) and the local page (serve)."}
"""Subcommand groups: each module of a group defines ``group_app``, the group's commands."""


def _modules(argv: Sequence[str]) -> list[str]:
    words = list(argv[:2])
    for n in (2, 1):
        key = " ".join(words[:n])
        if key in COMMANDS:
            return [COMMANDS[key]]
    if words and words[0] in GROUPS:  # the group's own --help
        return sorted({m for k, m in COMMANDS.items() if k.startswith(f"{words[0]} ")})
    return sorted(set(COMMANDS.values()))


def build(argv: Sequence[str] = ()) -> typer.Typer:
    """The app with the stage file(s) that ``argv`` (the words after ``prefpipe``) runs."""
    app = typer.Typer(
        help="prefpipe: human preferences on top of a baseline reward (DVC stages).",
        no_args_is_help=True,
        pretty_exceptions_enable=False,
    )
    groups = {g: typer.Typer(help=h, no_args_is_help=True) for g, h in GROUPS.items()}
    for name in _modules(argv):
        module = import_module(f"{__package__}.{name}")
        group = next((g for g, m in COMMANDS.items() if m == name and " " in g), None)
        if group is None:
            app.add_typer(module.app)
        else:
            groups[group.split()[0]].add_typer(module.group_app)
    for g, sub in groups.items():
        if sub.registered_commands or sub.registered_groups:
            app.add_typer(sub, name=g)
    return app


def main() -> None:
    build(sys.argv[1:])()


if __name__ == "__main__":
    main()
