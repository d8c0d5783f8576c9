"""Pool the items of several runs into one result set, and build its report (``prefpipe pool``).

DVC's cache stays on the machine that ran a stage, and one run on 2 cores covers a few seeds: five
seeds of a task may come from two runs, on two machines. A *result set* is a folder:
``params.yaml``, ``metrics/<stage>/<item>.json``, ``plots/<stage>/<item>.tsv``, optionally
the first seed's ``media/<stage>/<item>.{png,mp4}`` (those the report shows), and the report
built from them (``index.html``, ``metrics/checks.json``, ``report.json``, ``queries.json``,
``summary/``). A run's own ``reports/`` folder has the same layout, so it can be a source too.

:func:`pool` copies each seed's items from the one source that ran it, after checking that
every source ran the same params as the result set: all keys but ``profile``, ``seeds``,
``tasks``, ``report`` and the sections of tasks not pooled (``human.seed`` must match where the
per-task items come from). Which items to copy comes from params, never from listing folders
(DVC leaves the outputs of removed matrix items on disk). Nothing is written where the result
set goes until every check has passed; the new set is built next to it and moved into place in
one rename.

Written by hand: it is the pipeline's own layout, which no library knows.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from prefpipe.config import Params, ParamsError, load_params
from prefpipe.data import DataError
from prefpipe.io import atomic_path, write_json, write_metrics
from prefpipe.report import QueriesSpec, ReportPaths, build_report
from prefpipe.report.inputs import (
    OMEGA_STAGES,
    SEED_STAGES,
    TASK_STAGES,
    flatten,
    omega_humans,
    omega_item,
    seed_item,
)

IGNORED_KEYS = ("profile", "seeds", "tasks", "report", "human.seed")
"""Params keys in which a source may differ from the result set (dotted, or a section)."""
MANAGED = ("params.yaml", "index.html")
"""Top-level files of a result set that :func:`pool` writes; others (RUN.md) survive --replace."""
POOL_FILE = "metrics/pool.json"
"""In a result set: which source gave which seeds (written by :func:`pool`)."""
CORE_STAGES = ("train_baseline", "fit_reward", "evaluate_baseline", "sweep", "evaluate")
"""Stages whose metrics Table I and the acceptance checks read: required even with ``partial``."""


class PoolError(DataError):
    """The sources cannot be pooled as asked: the message names the source, file or key."""


@dataclass(frozen=True)
class Source:
    """A folder with ``metrics/``, ``plots/`` (and maybe ``media/``) and the seeds to take."""

    root: Path
    seeds: tuple[int, ...]

    @classmethod
    def parse(cls, spec: str) -> Source:
        """``DIR=SEEDS``, SEEDS comma-separated (``reports/seeds-social=0,1,2``)."""
        root, sep, seeds = spec.rpartition("=")
        if not sep or not root:
            raise PoolError(f"--source {spec!r}: want DIR=SEEDS (SEEDS comma-separated)")
        try:
            parsed = tuple(int(s) for s in seeds.split(","))
        except ValueError:
            raise PoolError(f"--source {spec!r}: seeds {seeds!r} are not integers") from None
        if len(set(parsed)) != len(parsed):
            raise PoolError(f"--source {spec!r}: a seed is listed twice")
        return cls(Path(root), parsed)

    @property
    def params_path(self) -> Path:
        """``DIR/params.yaml`` (a result set), else ``DIR/../params.yaml`` (a run's reports/)."""
        for p in (self.root / "params.yaml", self.root.parent / "params.yaml"):
            if p.is_file():
                return p
        raise PoolError(f"{self.root}: no params.yaml in it or in its parent (which params ran?)")


def _comparable(params: Params, tasks: Sequence[str]) -> dict[str, Any]:
    flat = flatten(params.model_dump(mode="json"))
    out = {}
    for key, value in flat.items():
        if any(key == k or key.startswith(f"{k}.") for k in IGNORED_KEYS):
            continue
        if key.startswith("task.") and key.split(".")[1] not in tasks:
            continue
        if key == "omegas":
            continue  # a source may hold more Omegas; checked on its own
        out[key] = value
    return out


def check_same_params(target: Params, source: Params, source_path: Path) -> None:
    """Raises :class:`PoolError` naming the first key in which ``source`` ran other params."""
    tasks = list(target.tasks)
    missing_tasks = [t for t in tasks if t not in source.tasks]
    if missing_tasks:
        raise PoolError(f"{source_path}: tasks {list(source.tasks)} lack {missing_tasks}")
    missing = sorted(set(omega_humans(target)) - set(omega_humans(source)))
    if missing:
        raise PoolError(f"{source_path}: omegas lack Omega_H {missing}")
    want, got = _comparable(target, tasks), _comparable(source, tasks)
    for key in sorted(set(want) | set(got)):
        if want.get(key) != got.get(key):
            raise PoolError(
                f"{source_path}: {key} = {got.get(key)!r}, but the result set's params have "
                f"{want.get(key)!r} (pooled items must come from the same params)"
            )


@dataclass(frozen=True)
class _Copy:
    src: Path
    rel: str
    """Where it goes, relative to the result set."""
    required: bool


def _item_files(
    params: Params, task: str, seed: int, partial: bool = False
) -> Iterator[tuple[str, bool]]:
    """Paths (relative to a result set) of one task and seed's items; True: required.

    ``partial``: only the metrics of :data:`CORE_STAGES` are required; curves and the other
    stages' metrics are copied where they exist (the report says "not run" for the rest).
    """
    full = not partial
    for stage in SEED_STAGES:
        yield f"metrics/{stage}/{seed_item(task, seed)}.json", full or stage in CORE_STAGES
    yield f"plots/train_baseline/{seed_item(task, seed)}.tsv", full
    if task in params.scratch.tasks:
        yield f"metrics/scratch/{seed_item(task, seed)}.json", True
        yield f"plots/scratch/{seed_item(task, seed)}.tsv", full
    for h in omega_humans(params):
        item = omega_item(task, h, seed)
        for stage in OMEGA_STAGES:
            yield f"metrics/{stage}/{item}.json", full or stage in CORE_STAGES
        yield f"plots/sweep/{item}.tsv", full
    if seed == params.seeds[0]:  # the media the report shows: the first seed's, top Omega_H
        top = omega_item(task, max(omega_humans(params)), seed)
        for ext in ("png", "mp4"):
            yield f"media/evaluate/{top}.{ext}", False
            yield f"media/evaluate_baseline/{seed_item(task, seed)}.{ext}", False


def plan(params: Params, sources: Sequence[Source], partial: bool = False) -> list[_Copy]:
    """Checks the sources against ``params`` and lists the files to copy into the set
    (``partial``: see :func:`_item_files`)."""
    owner: dict[int, Source] = {}
    for src in sources:
        sp = src.params_path
        try:
            sparams = load_params(sp)
        except ParamsError as err:
            raise PoolError(f"source {src.root}: {err}") from None
        check_same_params(params, sparams, sp)
        ran = set(sparams.seeds)
        for s in src.seeds:
            if s not in ran:
                raise PoolError(f"{sp}: seeds {list(sparams.seeds)} do not hold {s}")
            if s in owner:
                raise PoolError(f"seed {s} is given by both {owner[s].root} and {src.root}")
            owner[s] = src
    want = set(params.seeds)
    if set(owner) != want:
        raise PoolError(
            f"the result set's seeds {sorted(want)}: the sources give {sorted(owner)}"
            f" (missing {sorted(want - set(owner))}, extra {sorted(set(owner) - want)})"
        )
    copies = [
        _Copy(owner[s].root / rel, rel, required)
        for t in params.tasks
        for s in params.seeds
        for rel, required in _item_files(params, t, s, partial)
    ]
    human = owner.get(params.human.seed)
    if human is None:
        raise PoolError(f"human.seed {params.human.seed} is not among the seeds {sorted(want)}")
    hseed = load_params(human.params_path).human.seed
    if hseed != params.human.seed:
        raise PoolError(
            f"{human.params_path}: human.seed = {hseed}; the per-task items (clips, HIT files, "
            f"Z-test) of seed {params.human.seed} are not in it"
        )
    copies += [
        _Copy(human.root / f"metrics/{st}/{t}.json", f"metrics/{st}/{t}.json", False)
        for t in params.tasks
        for st in TASK_STAGES
    ]
    absent = [str(c.src) for c in copies if c.required and not c.src.is_file()]
    if absent:
        more = f" and {len(absent) - 5} more" if len(absent) > 5 else ""
        raise PoolError(f"{len(absent)} item files not found: {', '.join(absent[:5])}{more}")
    return copies


def pool(
    params_path: Path,
    sources: Sequence[Source],
    out: Path,
    replace: bool = False,
    params_label: str | None = None,
    partial: bool = False,
) -> dict[str, Any]:
    """Writes the result set ``out`` from ``sources`` with ``params_path``'s params, and its
    report. Returns the report's metrics, with what came from where.

    ``out`` must not exist unless ``replace``; on any error it is left as it was.
    ``params_label``: where the params came from, for ``metrics/pool.json`` (default: the path).
    ``partial``: a source may lack curves and the metrics of stages outside :data:`CORE_STAGES`
    (a result set that committed only those); ``metrics/pool.json`` lists what was missing.
    """
    params = load_params(params_path)
    if out.exists() and not replace:
        raise PoolError(f"{out}: exists (pass --replace to rebuild it)")
    if out.exists() and not out.is_dir():
        raise PoolError(f"{out}: exists and is not a folder")
    copies = plan(params, sources, partial)
    with atomic_path(out) as tmp:  # replaces out in one rename, only once all is written
        tmp.mkdir()
        shutil.copyfile(params_path, tmp / "params.yaml")
        copied = 0
        missing: list[str] = []
        for c in copies:
            if c.src.is_file():
                dst = tmp / c.rel
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(c.src, dst)
                copied += 1
            elif partial and not c.rel.startswith("media/"):
                missing.append(_shown(c.src))
        provenance = {
            "params": params_label or _shown(params_path),
            "sources": [
                {"dir": _shown(s.root), "seeds": list(s.seeds), "params": _shown(s.params_path)}
                for s in sources
            ],
            "human_seed": params.human.seed,
            "files_copied": copied,
            "partial": partial,
            "files_missing": missing,
        }
        write_json(provenance, tmp / POOL_FILE)
        if out.is_dir():  # keep what people wrote beside the set (RUN.md, notes)
            for f in out.iterdir():
                if f.is_file() and f.name not in MANAGED:
                    shutil.copy2(f, tmp / f.name)
        with contextlib.chdir(tmp):  # the report names its inputs relative to the result set
            metrics = _build(params)
    return {**metrics, **provenance}


def _build(params: Params) -> dict[str, Any]:
    """The report stage's outputs, in the current folder (a result set)."""
    paths = ReportPaths(
        "metrics/{stage}/{item}.json",
        "plots/{stage}/{item}.tsv",
        "media/{stage}/{item}.png",
        "media/{stage}/{item}.mp4",
    )
    r = params.report
    spec = QueriesSpec(r.queries_level, r.queries_keep, r.queries_window, {})
    result = build_report(params, paths, Path("index.html"), Path("params.yaml"), spec)
    result.write(
        Path("metrics/checks.json"), Path("metrics/queries.json"), "metrics/summary/{task}.json"
    )
    write_metrics(result.metrics, "metrics/report.json")
    return result.metrics


def _shown(path: Path) -> str:
    """``path`` relative to the working directory when it lies inside it (a committed set then
    names no machine-local folder), else as given."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)
