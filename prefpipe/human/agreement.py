"""How often people agree with the synthetic oracle, and with each other (paper, Sec. V-C).

Agreement is counted per query, between the human label of the query (the aggregate of its
answers, :mod:`prefpipe.human.mturk`) and the oracle's label of the same query. A query counts as
an agreement only when the human label is decisive (prefers a or b) and the oracle prefers the
same segment. Indecisive human labels ("can't tell" (0.5, 0.5) and "not comparable" (0, 0)) count as
disagreements, as in the paper (273 agreements, 127 disagreements of which 34 indecisive), and
are also reported on their own.

The one-sided Z-test asks whether people agree with the oracle less often than the oracle agrees
with its own noise-free preference, ``p0 = 1 - error_rate``. It is statsmodels'
``proportions_ztest(count, nobs, value=p0, alternative="smaller")`` with its default
``prop_var=False``: the standard error uses the *sample* proportion,
``z = (p_hat - p0) / sqrt(p_hat (1 - p_hat) / n)``. That is the setting that reproduces the
paper: 273 of 400 against p0 = 0.9 gives z = -9.345 (the null-proportion standard error,
``prop_var=p0``, would give -14.5).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa
from statsmodels.stats.proportion import proportions_ztest

from prefpipe.data import DataError
from prefpipe.human.answers import CHOICES, label_category


def _categories(df: pd.DataFrame) -> np.ndarray:
    a = df["pref_a"].to_numpy(dtype=float)
    b = df["pref_b"].to_numpy(dtype=float)
    return np.array([label_category(x, y) for x, y in zip(a, b, strict=True)], dtype=object)


def _finite(x: float) -> float | None:
    """``x`` as a float, or None where it is NaN / infinite (metrics JSON allows no NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def agreement_ztest(count: int, nobs: int, p0: float) -> tuple[float, float]:
    """One-sided Z-test of H0: agreement proportion >= p0 against H1: it is smaller.

    statsmodels' ``proportions_ztest`` with ``prop_var=False`` (the sample proportion in the
    standard error), which reproduces the paper's z = -9.345 for 273 / 400 against 0.9.

    Returns:
        ``(z, p_value)``; ``z`` is -inf / +inf when all or no queries agree (zero sample
        variance).

    Raises:
        ValueError: ``nobs < 1``, ``count`` outside ``[0, nobs]`` or ``p0`` outside (0, 1).
    """
    if nobs < 1 or not 0 <= count <= nobs:
        raise ValueError(f"count = {count}, nobs = {nobs}: need 0 <= count <= nobs, nobs >= 1")
    if not 0 < p0 < 1:
        raise ValueError(f"p0 = {p0!r}: must be in (0, 1)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # zero variance at count 0 or nobs
        z, p = proportions_ztest(count, nobs, value=p0, alternative="smaller", prop_var=False)
    return float(z), float(p)


def _counts(cats: np.ndarray, agree: np.ndarray) -> dict[str, Any]:
    n = len(cats)
    n_agree = int(agree.sum())
    return {
        "n": n,
        "agree": n_agree,
        "disagree": n - n_agree,
        "cant_tell": int((cats == "cant_tell").sum()),
        "not_comparable": int((cats == "not_comparable").sum()),
        "indecisive": int(np.isin(cats, ("cant_tell", "not_comparable")).sum()),
        "agreement_rate": n_agree / n if n else None,
    }


def _join(human: pd.DataFrame, oracle: pd.DataFrame, what: str) -> pd.DataFrame:
    for name, df in ((what, human), ("oracle labels", oracle)):
        missing = [c for c in ("query_id", "pref_a", "pref_b") if c not in df.columns]
        if missing:
            raise DataError(f"{name} lack column {missing[0]!r}")
    dup = oracle["query_id"].duplicated()
    if dup.any():
        qid = int(oracle["query_id"][dup].iloc[0])
        raise DataError(f"oracle labels hold query_id {qid} more than once")
    return human.merge(
        oracle[["query_id", "pref_a", "pref_b"]], on="query_id", suffixes=("", "_oracle")
    )


def _agrees(joined: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    human = _categories(joined)
    oracle = _categories(
        joined[["pref_a_oracle", "pref_b_oracle"]].set_axis(["pref_a", "pref_b"], axis=1)
    )
    decisive = np.isin(human, ("left", "right"))
    return human, decisive & (human == oracle)


def worker_agreement(answers: pd.DataFrame, oracle: pd.DataFrame) -> list[dict[str, Any]]:
    """Per-worker agreement of single answers with the oracle, sorted by worker id.

    Args:
        answers: accepted answers, columns WorkerId, query_id, pref_a, pref_b
            (:attr:`prefpipe.human.mturk.ImportResult.answers`).
        oracle: the oracle's labels, columns query_id, pref_a, pref_b.
    """
    if "WorkerId" not in answers.columns:
        raise DataError("answers lack column 'WorkerId'")
    joined = _join(answers, oracle, "answers")
    cats, agree = _agrees(joined)
    workers = joined["WorkerId"].astype(str).to_numpy()
    return [
        {"worker": w, **_counts(cats[workers == w], agree[workers == w])}
        for w in sorted(set(workers.tolist()))
    ]


def inter_annotator(answers: pd.DataFrame) -> dict[str, Any]:
    """Fleiss' kappa between workers on queries that several workers answered.

    Fleiss' kappa needs the same number of raters for every subject. We use the most common
    number ``m >= 2`` of answers per query (the larger on a tie), and every query with at least
    ``m`` answers, taking its first ``m`` answers in input order, so no query is dropped only
    because one extra worker answered it.

    Args:
        answers: accepted answers, columns query_id, pref_a, pref_b, in input order.

    Returns:
        ``{"n_queries", "raters_per_query", "fleiss_kappa"}``; kappa is None when no query has
        two answers or every answer falls in one category (kappa undefined).
    """
    cats = _categories(answers)
    codes = np.array([CHOICES.index(c) for c in cats], dtype=np.int64)
    qids = answers["query_id"].to_numpy()
    per_query: dict[int, list[int]] = {}
    for q, c in zip(qids.tolist(), codes.tolist(), strict=True):
        per_query.setdefault(int(q), []).append(c)
    sizes = [len(v) for v in per_query.values() if len(v) >= 2]
    if not sizes:
        return {"n_queries": 0, "raters_per_query": None, "fleiss_kappa": None}
    values, freq = np.unique(sizes, return_counts=True)
    m = int(values[freq == freq.max()].max())
    data = np.array([v[:m] for v in per_query.values() if len(v) >= m], dtype=np.int64)
    table, _ = aggregate_raters(data, n_cat=len(CHOICES))
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        kappa = fleiss_kappa(table, method="fleiss")
    return {"n_queries": len(data), "raters_per_query": m, "fleiss_kappa": _finite(kappa)}


def agreement_metrics(
    human: pd.DataFrame,
    oracle: pd.DataFrame,
    error_rate: float,
    answers: pd.DataFrame | None = None,
) -> dict[str, Any]:
    """Human-vs-oracle agreement on the same queries, with the paper's one-sided Z-test.

    Args:
        human: one human label per query, columns query_id, pref_a, pref_b
            (:attr:`prefpipe.human.mturk.ImportResult.labels`).
        oracle: the oracle's labels, columns query_id, pref_a, pref_b.
        error_rate: the oracle's error rate; the null proportion is ``p0 = 1 - error_rate``.
        answers: accepted single answers with WorkerId, for per-worker and inter-annotator
            agreement (optional).

    Returns:
        A plain dict for a metrics JSON: counts (n, agree, disagree, indecisive, cant_tell,
        not_comparable, agreement_rate), ``p0``, ``z``, ``p_value``, ``ztest`` (the settings),
        ``n_human_only`` (human-labelled queries the oracle did not label), and with
        ``answers`` also ``per_worker`` and ``inter_annotator``.

    Raises:
        DataError: a table lacks a column, holds a query twice, or no query is in both.
        ValueError: ``error_rate`` outside [0, 1).
    """
    if not 0 <= error_rate < 1:
        raise ValueError(f"error_rate = {error_rate!r}: must be in [0, 1)")
    if human["query_id"].duplicated().any():
        qid = int(human["query_id"][human["query_id"].duplicated()].iloc[0])
        raise DataError(f"human labels hold query_id {qid} more than once")
    joined = _join(human, oracle, "human labels")
    if joined.empty:
        raise DataError("no query has both a human and an oracle label")
    cats, agree = _agrees(joined)
    counts = _counts(cats, agree)
    p0 = 1.0 - error_rate
    if p0 < 1:
        z, p = agreement_ztest(counts["agree"], counts["n"], p0)
    else:  # a 0%-error oracle: H0 "always agree" is refuted by a single disagreement
        z, p = (math.nan, math.nan)
    out: dict[str, Any] = {
        **counts,
        "p0": p0,
        "z": _finite(z),
        "p_value": _finite(p),
        "ztest": {
            "function": "statsmodels.stats.proportion.proportions_ztest",
            "alternative": "smaller",
            "prop_var": False,
            "std_from": "sample proportion",
        },
        "n_human_only": int(len(human) - len(joined)),
    }
    if answers is not None:
        out["per_worker"] = worker_agreement(answers, oracle)
        out["inter_annotator"] = inter_annotator(answers)
    return out


def summarize(metrics: Mapping[str, Any]) -> str:
    """One line for a log: ``273/400 agree (68.2%), 34 indecisive; z = -9.345, p = 4.6e-21``."""
    rate = metrics.get("agreement_rate")
    z, p = metrics.get("z"), metrics.get("p_value")
    return (
        f"{metrics['agree']}/{metrics['n']} agree"
        + (f" ({100 * rate:.1f}%)" if rate is not None else "")
        + f", {metrics['indecisive']} indecisive; "
        + (f"z = {z:.3f}, p = {p:.2g}" if z is not None and p is not None else "z undefined")
    )
