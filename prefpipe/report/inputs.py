"""The report's inputs: every stage's metrics JSON and curve TSV for the items params lists.

Which items exist comes from params (tasks x Omega_H x seeds), never from listing folders: DVC
leaves the outputs of a removed matrix item on disk. A file that is missing is ``None`` and the
report says "not run" in its place; a file that exists but does not parse is an error naming it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from prefpipe.checks import TaskMetrics
from prefpipe.config import Omega, Params
from prefpipe.data import DataError
from prefpipe.pipeline.items import item_name, omega_of

Metrics = dict[str, Any]

SEED_STAGES = (
    "train_baseline",
    "sample_rollouts",
    "make_queries",
    "label",
    "fit_reward",
    "evaluate_baseline",
)
"""Stages with one item per task and seed (``<task>-<seed>``)."""
TASK_STAGES = ("render_queries", "export_hits", "ztest")
"""Stages with one item per task (``<task>``)."""
OMEGA_STAGES = ("sweep", "evaluate")
"""Stages with one item per task, Omega_H and seed (``<task>-<Omega_H>-<seed>``)."""


@dataclass(frozen=True)
class ReportPaths:
    """Where the stages put their files, as patterns with ``{stage}`` and ``{item}`` (dvc.yaml
    gives them; the defaults are the repo's layout)."""

    metrics: str = "reports/metrics/{stage}/{item}.json"
    curve: str = "reports/plots/{stage}/{item}.tsv"
    filmstrip: str = "reports/media/{stage}/{item}.png"
    """evaluate's (and evaluate_baseline's) strip of its first evaluation episode."""
    clip: str = "reports/media/{stage}/{item}.mp4"
    recording: str = "reports/recordings/{item}.rrd"
    """evaluate's Rerun recording of its episodes (``{item}`` only: the path images' scene)."""
    baseline_recording: str = "reports/recordings/baseline/{item}.rrd"
    """evaluate_baseline's (pi_beta's) recording."""

    def recording_of(self, stage: str, item: str) -> Path:
        pattern = self.baseline_recording if stage == "evaluate_baseline" else self.recording
        return Path(pattern.format(item=item))

    def metrics_of(self, stage: str, item: str) -> Path:
        return Path(self.metrics.format(stage=stage, item=item))

    def curve_of(self, stage: str, item: str) -> Path:
        return Path(self.curve.format(stage=stage, item=item))

    def filmstrip_of(self, stage: str, item: str) -> Path:
        return Path(self.filmstrip.format(stage=stage, item=item))

    def clip_of(self, stage: str, item: str) -> Path:
        return Path(self.clip.format(stage=stage, item=item))


def omega_humans(params: Params) -> list[float]:
    """Omega_H of every Omega in params, in params order (an Omega, or its Omega_H alone)."""
    omegas: tuple[Any, ...] = tuple(params.omegas)
    return [float(o.human) if isinstance(o, Omega) else float(o) for o in omegas]


def seed_item(task: str, seed: int) -> str:
    return item_name(task, seed)


def omega_item(task: str, omega_h: float, seed: int) -> str:
    return item_name(task, seed, omega_of(omega_h))


def read_metrics(path: Path) -> Metrics | None:
    """A stage's metrics JSON; None when the stage has not run (the file is missing)."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except json.JSONDecodeError as err:
        raise DataError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise DataError(f"{path}: expected a JSON object of metrics, got {type(data).__name__}")
    return data


def read_curve(path: Path) -> pd.DataFrame | None:
    """A learning curve TSV (``step`` and value columns); None when missing."""
    if not path.exists():
        return None
    if path.stat().st_size == 0:
        return pd.DataFrame({"step": []})
    try:
        df = pd.read_csv(path, sep="\t")
    except (pd.errors.ParserError, UnicodeDecodeError) as err:
        raise DataError(f"{path}: not a TSV table ({err})") from None
    if "step" not in df:
        raise DataError(f"{path}: row 1 (header): no 'step' column (columns: {list(df.columns)})")
    for col in df.columns:
        if not pd.api.types.is_numeric_dtype(df[col]):
            bad = pd.to_numeric(df[col], errors="coerce").isna() & df[col].notna()
            row = int(bad.to_numpy().argmax()) + 2
            raise DataError(
                f"{path}: row {row}, field {col!r}: not a number ({df[col][row - 2]!r})"
            )
    return df


@dataclass
class TaskInputs:
    """Everything the report reads for one task; ``None`` marks an item that has not run."""

    task: str
    seeds: tuple[int, ...]
    omegas: tuple[float, ...]
    per_seed: dict[str, list[Metrics | None]]
    """Stage in :data:`SEED_STAGES` -> metrics per seed."""
    per_task: dict[str, Metrics | None]
    """Stage in :data:`TASK_STAGES` -> metrics."""
    per_omega: dict[str, dict[float, list[Metrics | None]]]
    """Stage in :data:`OMEGA_STAGES` -> Omega_H -> metrics per seed."""
    baseline_curves: list[pd.DataFrame | None] = field(default_factory=list)
    sweep_curves: dict[float, list[pd.DataFrame | None]] = field(default_factory=dict)
    scratch_curves: list[pd.DataFrame | None] | None = None
    """The scratch stage's curve per seed; None when ``scratch.tasks`` does not list the task."""
    missing: list[str] = field(default_factory=list)
    """Paths of the inputs not found, for the "not run" list."""

    def metrics(self, preference_weight: float) -> TaskMetrics:
        """The view :mod:`prefpipe.checks` works on."""
        return TaskMetrics(
            task=self.task,
            seeds=self.seeds,
            evaluate=self.per_omega["evaluate"],
            baseline=self.per_seed["evaluate_baseline"],
            train_baseline=self.per_seed["train_baseline"],
            preference_weight=preference_weight,
        )


def load_task(params: Params, paths: ReportPaths, task: str) -> TaskInputs:
    """Reads every metrics file and curve of ``task``'s items."""
    seeds = tuple(params.seeds)
    omegas = tuple(omega_humans(params))
    missing: list[str] = []

    def get(stage: str, item: str) -> Metrics | None:
        p = paths.metrics_of(stage, item)
        m = read_metrics(p)
        if m is None:
            missing.append(str(p))
        return m

    def curve(stage: str, item: str) -> pd.DataFrame | None:
        p = paths.curve_of(stage, item)
        c = read_curve(p)
        if c is None:
            missing.append(str(p))
        return c

    per_seed = {st: [get(st, seed_item(task, s)) for s in seeds] for st in SEED_STAGES}
    per_task = {st: get(st, task) for st in TASK_STAGES}
    per_omega = {
        st: {h: [get(st, omega_item(task, h, s)) for s in seeds] for h in omegas}
        for st in OMEGA_STAGES
    }
    return TaskInputs(
        task=task,
        seeds=seeds,
        omegas=omegas,
        per_seed=per_seed,
        per_task=per_task,
        per_omega=per_omega,
        baseline_curves=[curve("train_baseline", seed_item(task, s)) for s in seeds],
        sweep_curves={h: [curve("sweep", omega_item(task, h, s)) for s in seeds] for h in omegas},
        scratch_curves=(
            [curve("scratch", seed_item(task, s)) for s in seeds]
            if task in params.scratch.tasks
            else None
        ),
        missing=missing,
    )


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as dotted keys (``{"a": {"b": 1}}`` -> ``{"a.b": 1}``)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, f"{key}."))
        else:
            out[key] = v
    return out
