"""Tables the stages exchange (queries, labels, answers): parquet or CSV, read with checks."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from prefpipe.data import DataError
from prefpipe.io import atomic_path

LABEL_COLUMNS = ("query_id", "pref_a", "pref_b", "source")


def write_table(df: pd.DataFrame, path: Path) -> None:
    """Writes a table as parquet or CSV (by suffix), atomically."""
    with atomic_path(path) as tmp:
        if path.suffix == ".parquet":
            df.to_parquet(tmp, index=False)
        else:
            df.to_csv(tmp, index=False)


def read_table(path: Path, required: Sequence[str]) -> pd.DataFrame:
    """Reads a parquet or CSV table and checks that it holds the required columns."""
    try:
        df = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except Exception as err:  # pyarrow and pandas raise many types for a damaged file
        raise DataError(f"{path}: not a readable table ({type(err).__name__}: {err})") from None
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise DataError(f"{path}: missing column {missing[0]!r}")
    return df


def join_labels(queries: pd.DataFrame, labels: pd.DataFrame, labels_path: Path) -> pd.DataFrame:
    """Queries that have a label, with the label's columns, in query order."""
    if labels.empty:
        raise DataError(f"{labels_path}: holds no labels")
    unknown = sorted(set(labels["query_id"]) - set(queries["query_id"]))
    if unknown:
        row = int(np.flatnonzero(labels["query_id"].to_numpy() == unknown[0])[0]) + 2
        raise DataError(f"{labels_path}: row {row}: query_id {unknown[0]} is not in the queries")
    dup = labels["query_id"].duplicated()
    if dup.any():
        row = int(np.flatnonzero(dup.to_numpy())[0]) + 2
        raise DataError(
            f"{labels_path}: row {row}: query_id {labels['query_id'].iloc[row - 2]} "
            "is labelled twice"
        )
    prefs_df = labels[["pref_a", "pref_b"]].apply(pd.to_numeric, errors="coerce")
    nan = prefs_df.isna().any(axis=1).to_numpy()
    if nan.any():
        row = int(np.flatnonzero(nan)[0])
        raise DataError(
            f"{labels_path}: row {row + 2}: pref_a/pref_b = "
            f"{tuple(labels[['pref_a', 'pref_b']].iloc[row])} is not a number"
        )
    prefs = prefs_df.to_numpy(dtype=float)
    # (1,0), (0,1), (0.5,0.5), (0,0), or a soft label (p, 1-p) from averaging several answers.
    total = prefs.sum(axis=1)
    ok = ((prefs >= 0) & (prefs <= 1)).all(axis=1) & ((np.abs(total - 1) < 1e-6) | (total == 0))
    bad = np.flatnonzero(~ok)
    if len(bad):
        raise DataError(
            f"{labels_path}: row {int(bad[0]) + 2}: pref_a/pref_b = "
            f"{tuple(prefs[bad[0]].tolist())} is not (1,0), (0,1), (0.5,0.5), (0,0) or (p, 1-p)"
        )
    return queries.merge(labels, on="query_id", how="inner", validate="one_to_one")
