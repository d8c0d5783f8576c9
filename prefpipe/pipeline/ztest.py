"""ztest: people vs the error-free heuristic on the same queries (paper Sec. V-C)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefpipe.config import Params
from prefpipe.human.agreement import agreement_metrics
from prefpipe.tables import read_table


def agreement(params: Params, task_name: str, labels_dir: Path) -> dict[str, Any]:
    """Agreement of people with the heuristic and the one-sided proportions Z-test against
    p0 = 1 - the chosen teacher's ``mistake`` (``label.teachers.<label.teacher>``), from the label
    stage's folder."""
    human = read_table(labels_dir / "human.parquet", ("query_id", "pref_a", "pref_b"))
    if human.empty:
        return {"human_queries": 0}
    heuristic = read_table(labels_dir / "heuristic.parquet", ("query_id", "pref_a", "pref_b"))
    answers = read_table(labels_dir / "answers.parquet", ("query_id", "WorkerId"))
    out = agreement_metrics(
        human, heuristic, params.label.teachers[params.label.teacher].mistake, answers
    )
    out["human_queries"] = len(human)
    return out
