"""Step 3 (make_queries): uniformly random segment pairs; and reading them back, checked."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from prefpipe.config import Params
from prefpipe.data import DataError, Rollouts
from prefpipe.pairs import make_queries
from prefpipe.pipeline.items import resolve_task
from prefpipe.tables import LABEL_COLUMNS, join_labels, read_table, write_table

QUERY_COLUMNS = ("query_id", "round", "episode_a", "start_a", "episode_b", "start_b")


def build_queries(
    params: Params, task_name: str, seed: int, rollouts_path: Path, out_path: Path
) -> dict[str, Any]:
    """Step 3: uniformly random segment pairs with stable ids, split into rounds (drawn with
    ``queries.seed + seed``, ``seed`` being the run's)."""
    cfg = resolve_task(params, task_name).cfg
    q = params.queries
    rollouts = Rollouts.load(rollouts_path)
    rng = np.random.default_rng(q.seed + seed)
    k = cfg.segment_length
    table = make_queries(
        rollouts,
        k,
        q.n_queries,
        q.rounds,
        rng,
        0,
        q.end_fraction,
        q.pairing,
        q.episode_uniform,
        q.tail_fraction,
    )
    write_table(table, out_path)
    return {"queries": len(table), "rounds": q.rounds}


def load_queries(path: Path) -> pd.DataFrame:
    """The queries table, its index columns checked to be whole numbers >= 0 (a hand-edited
    table gets the file, row and column of its first bad cell) and its ids unique."""
    df = read_table(path, QUERY_COLUMNS)
    header = 1 if path.suffix != ".parquet" else 0  # CSV rows count from the header line
    for col in QUERY_COLUMNS:
        values = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(values) | (values < 0) | (values != np.round(values))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DataError(
                f"{path}: row {i + 1 + header}: {col} = {df[col].iloc[i]!r}: must be a whole "
                "number >= 0"
            )
        df[col] = values.astype(np.int64)
    dup = df["query_id"].duplicated(keep="first").to_numpy()
    if dup.any():
        i = int(np.flatnonzero(dup)[0])
        raise DataError(
            f"{path}: row {i + 1 + header}: query_id = {df['query_id'].iloc[i]}: appears more "
            "than once; every query needs its own id"
        )
    return df


def load_labelled(
    rollouts_path: Path, queries_path: Path, labels_path: Path
) -> tuple[Rollouts, pd.DataFrame]:
    """Rollouts and the queries joined with their labels (one row per labelled query)."""
    rollouts = Rollouts.load(rollouts_path)
    queries = load_queries(queries_path)
    labels = read_table(labels_path, LABEL_COLUMNS)
    return rollouts, join_labels(queries, labels, labels_path)
