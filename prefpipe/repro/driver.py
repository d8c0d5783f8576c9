"""The whole ``prefpipe repro``: plan, stage items on the engine, then plain ``dvc repro``."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from prefpipe.repro.engines import Engine, make_runner
from prefpipe.repro.isolated import (
    IsolatedModeError,
    Worker,
    isolated_command,
    isolated_setup,
    restore_items,
)
from prefpipe.repro.plan import plan
from prefpipe.repro.proc import dvc
from prefpipe.repro.runcache import push_run_cache, save_run_cache
from prefpipe.repro.schedule import Interrupted, Outcome, item_command, run_items


def parallel_repro(
    root: Path,
    jobs: int | None = None,
    engine: Engine = "local",
    targets: Iterable[str] = (),
    address: str | None = None,
    say: Callable[[str], None] = print,
    force: bool = False,
    isolated: bool = False,
    git_url: str | None = None,
    workdir: str | None = None,
    worker: Worker | None = None,
    slurm: dict[str, Any] | None = None,
) -> Outcome:
    """The whole ``prefpipe repro``: matrix and foreach items and what they need on the engine,
    then the rest (the report) with plain ``dvc repro``.

    With ``force``, the selected matrix and foreach items run even if up to date (upstream
    stages do not).
    With ``isolated``, workers share no filesystem with this one (see the package docstring);
    ``git_url`` (default: the ``origin`` remote) is what they clone, ``workdir`` where, and
    ``worker`` how each is started. ``slurm``: submitit's executor parameters
    (``slurm_partition``, ``timeout_min``, ...).

    Raises:
        ValueError: ``isolated`` without a ``worker``.
        EngineMissing: the engine's optional dependency is not installed.
        IsolatedModeError: ``isolated``, and the repo is not ready for it (see
            :func:`isolated_setup`), or the push to the DVC remote failed.
        subprocess.CalledProcessError: a plain ``dvc repro`` (upstream, aggregation) failed.
        KeyboardInterrupt: Ctrl-C; the items that had finished are recorded in dvc.lock.
    """
    if isolated and worker is None:
        raise ValueError("isolated=True needs worker: the command that runs one item")
    jobs = jobs or os.cpu_count() or 1
    runner = make_runner(engine, address, slurm)  # fail on a missing engine before any work
    targets = tuple(targets)
    iso = None
    if worker is not None and isolated:  # upstream on the driver, pushed for the workers
        first = plan(root, targets)
        iso = isolated_setup(root, first, git_url, workdir, code=worker.code)
        if first.upstream:
            say(f"upstream: dvc repro {' '.join(first.upstream)}")
            dvc(["repro", *first.upstream], root)
    p = plan(root, targets, force=force, with_upstream=not isolated)
    if iso is not None:
        # Everything the workers need that they will not compute: upstream stages and matrix
        # items already up to date, their outputs and run-cache entries.
        needed = sorted({n for v in p.needs.values() for n in v if n not in p.items})
        say(f"pushing {len(needed)} stage outputs and the run-cache to DVC remote "
            f"'{iso.remote_name}'")  # fmt: skip
        try:
            push_run_cache(root, iso.remote_name, needed)
        except Exception as err:  # dvc raises its own error types, or the CLI exits non-zero
            detail = getattr(err, "stderr", None) or err
            raise IsolatedModeError(
                f"pushing to DVC remote '{iso.remote_name}' ({iso.remote_url}) failed: {detail}"
            ) from None
    where = f"{engine}, isolated clones of {iso.rev[:10]}" if iso else engine
    n_items = sum(i in p.needs for i in p.items)
    say(
        f"{n_items} of {len(p.all_items)} matrix and foreach items and "
        f"{len(p.items) - n_items} upstream "
        f"stage items to run, {jobs} at a time on {where}"
    )

    def cmd_for(item: str) -> list[str]:
        forced = force and item in p.needs  # matrix and foreach items only; upstream never
        if iso is None or worker is None:
            return item_command(item, forced)
        return isolated_command(worker, item, p.needs[item], iso, forced)

    try:
        out = run_items(p.items, runner, jobs, root, say, cmd_for=cmd_for, shared_fs=iso is None)
    except Interrupted as stop:
        if iso is not None:  # what finished is on the remote: record it here too
            restore_items(root, stop.outcome.done, iso.remote_name, p.needs)
        else:
            save_run_cache(root, stop.outcome.done)
        raise KeyboardInterrupt from None
    if iso is None:
        # DVC writes no run-cache entry for an item with a cache: false file under outs (every
        # stage's metrics JSON; see runcache): record them, so that a params change undone later,
        # or a worktree with the same inputs, restores these items instead of running them again.
        save_run_cache(root, out.done)
    else:
        say(f"restoring {len(out.done)} items from the run-cache")
        restored, ran, lost = restore_items(root, out.done, iso.remote_name, p.needs)
        for item in ran:
            say(f"warning: {item} was not in the run-cache and ran again here")
        for item, why in lost.items():
            out.done.remove(item)
            out.failed[item] = why
        out.restored, out.reran = restored, ran
    if out.failed:
        return out
    say("aggregating: dvc repro")
    dvc(["repro"] if not targets else ["repro", *targets], root)
    return out
