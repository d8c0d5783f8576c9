"""Import of human answers: Amazon MTurk batch-results CSVs and the local labelling page's CSV.

Both files have the columns of an MTurk batch-results CSV (the local page writes the same ones,
:data:`~prefpipe.human.answers.PAGE_CSV_COLUMNS`). Read: ``AssignmentId``, ``WorkerId``,
``AssignmentStatus``, ``Input.query_id``, ``Input.task`` and the answer, either the per-field
``Answer.choice`` (``left`` / ``right`` / ``cant_tell`` / ``not_comparable``) or the JSON
``Answer.taskAnswers`` of crowd-html-elements; ``HITId``, ``WorkTimeInSeconds``, the times
(``SubmitTime``, ``ApprovalTime``, ``RejectionTime``) and the requester's ``Reject`` column are
used when present. Every other column is ignored. :func:`~prefpipe.human.batch.answer_files`
lists a folder's CSVs and names every other file in one error.

Every data row is either accepted as one answer or written to the rejects table with its file,
line and reason, so nothing is lost silently (accepted + rejected == input rows; blank lines are
not rows). A row is rejected when:

- it has a different number of fields than the header;
- its AssignmentId occurs in another row that is used instead: a duplicate, or an older status
  of the assignment (:mod:`prefpipe.human.assignments`; ``superseded_by`` names that row);
- its assignment was rejected on MTurk (``AssignmentStatus == Rejected``), the status is not
  one of Submitted / Approved / Rejected, or the requester filled its ``Reject`` column;
- its ``AssignmentId`` or ``WorkerId`` is empty;
- its query id is not an integer or not in the query table;
- its ``Input.task`` is not the task being imported;
- it does not answer a published HIT (:mod:`prefpipe.human.published`): its query id is in no
  HIT input CSV of the export, or one of its ``Input.*`` values (task, clip URLs) is not the
  published row's; a row of the local labelling page must answer a query of the round the page
  served, with the page's clip URLs;
- its answer is empty, unknown or unparseable;
- its worker already answered the same query in an accepted row: the later answer is rejected.

A ``WorkTimeInSeconds`` that is not a number of seconds in [0, one year] is read as unknown
(NaN): the answer stands, its time is not trusted. A file-level problem (not UTF-8 text, not
CSV, no header, a required column missing) stops the import with one
:class:`~prefpipe.data.DataError` naming the file and the column: a wrong file is a mistake to
fix, not rows to reject. The answers of one query are then aggregated into one label
(:func:`aggregate_answers`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from prefpipe.data import DataError
from prefpipe.human.answers import (
    ANSWER_TABLE_COLUMNS,
    CHOICE_LABELS,
    CHOICES,
    HUMAN_LABEL_COLUMNS,
    REJECT_COLUMNS,
    STATUS_REJECTED,
    STATUSES,
    WORK_TIME_COLUMN,
    Choice,
    normalize_choice,
)
from prefpipe.human.assignments import reject_mark, resolve_assignments
from prefpipe.human.batch import Record, parse_task_answers, read_answers_csv
from prefpipe.human.published import Published

Aggregate = Literal["majority", "mean"]

MAX_WORK_TIME_S = 366 * 24 * 3600
"""The longest believable WorkTimeInSeconds (MTurk's longest assignment duration is a year)."""


@dataclass(frozen=True)
class ImportResult:
    """What an import gives: one label per answered query, every accepted answer, every reject."""

    labels: pd.DataFrame
    """One row per answered query, sorted by query id, columns
    :data:`~prefpipe.human.answers.HUMAN_LABEL_COLUMNS` (n_answers counts not_comparable
    answers too)."""
    answers: pd.DataFrame
    """One row per accepted answer, in input order, columns
    :data:`~prefpipe.human.answers.ANSWER_TABLE_COLUMNS`; the input of per-worker and
    inter-annotator agreement."""
    rejects: pd.DataFrame
    """One row per rejected input row, columns :data:`~prefpipe.human.answers.REJECT_COLUMNS`
    (file, row, reason, superseded_by, raw)."""
    n_rows: int
    """Data rows read from all files (blank lines are not rows)."""

    def __post_init__(self) -> None:
        if len(self.answers) + len(self.rejects) != self.n_rows:
            raise AssertionError(
                f"{len(self.answers)} accepted + {len(self.rejects)} rejected != {self.n_rows} rows"
            )


class _Reject(Exception):
    """One input row is rejected; the message is the reason."""

    def __init__(self, reason: str, superseded_by: str = "") -> None:
        super().__init__(reason)
        self.superseded_by = superseded_by


def _answer(row: dict[str, str]) -> Choice:
    per_field = row.get("Answer.choice", "").strip()
    as_json = row.get("Answer.taskAnswers", "").strip()
    if not per_field and not as_json:
        raise _Reject("empty answer")
    try:
        a = normalize_choice(per_field) if per_field else None
        b = parse_task_answers(as_json) if as_json else None
    except ValueError as err:
        raise _Reject(str(err)) from None
    if a is not None and b is not None and a != b:
        raise _Reject(f"Answer.choice {a!r} and Answer.taskAnswers {b!r} disagree")
    choice = a if a is not None else b
    assert choice is not None
    return choice


def _query_id(value: str) -> int:
    v = value.strip()
    if not v:
        raise _Reject("empty Input.query_id")
    try:
        return int(v)
    except ValueError:
        raise _Reject(f"Input.query_id {value[:40]!r} is not an integer") from None


def _work_time(value: str) -> float:
    """Seconds, or NaN when empty, not a number, or outside [0, :data:`MAX_WORK_TIME_S`]."""
    try:
        t = float(value)
    except ValueError:
        return math.nan
    return t if 0 <= t <= MAX_WORK_TIME_S else math.nan


# --- Import -------------------------------------------------------------------------------


def import_answers(
    paths: Sequence[Path],
    queries: pd.DataFrame,
    task: str,
    aggregate: Aggregate = "majority",
    *,
    published: Published,
) -> ImportResult:
    """Reads answer CSVs, checks every row, and aggregates the accepted answers per query.

    Args:
        paths: MTurk batch-results CSVs or local labelling page CSVs, read in this order, which
            decides which of two equal duplicates is used (pass
            :func:`~prefpipe.human.batch.answer_files` of the folder).
        queries: the query table (needs column query_id).
        task: the task name; rows whose ``Input.task`` differs are rejected.
        aggregate: how several answers of one query become one label
            (:func:`aggregate_answers`).
        published: the HITs the export published
            (:func:`~prefpipe.human.published.read_published` of ``data/hits/<task>/``); an
            answer to anything else is rejected.

    Returns:
        Labels, accepted answers and rejects (see :class:`ImportResult`).

    Raises:
        DataError: a file is not a CSV or lacks a required column (names the file and column).
    """
    if aggregate not in ("majority", "mean"):
        raise ValueError(f"aggregate = {aggregate!r}: must be 'majority' or 'mean'")
    if "query_id" not in queries.columns:
        raise DataError("queries table lacks column 'query_id'")
    known = {int(q) for q in queries["query_id"].to_numpy()}
    records = [rec for p in paths for rec in read_answers_csv(Path(p))]
    resolution = resolve_assignments(records)
    accepted: list[dict[str, Any]] = []
    rejects: list[dict[str, Any]] = []
    seen_worker_query: set[tuple[str, int]] = set()
    for i, rec in enumerate(records):
        try:
            if rec.row is None:
                raise _Reject(f"row has {len(rec.fields)} fields, the header has {len(rec.header)}")
            if i in resolution.not_used:
                verdict = resolution.not_used[i]
                raise _Reject(verdict.reason, verdict.superseded_by)
            row = _check_row(rec, rec.row, known, task, published, resolution.marked.get(i, ""))
            key = (row["WorkerId"], row["query_id"])
            if key in seen_worker_query:
                raise _Reject(
                    f"worker {key[0]!r} already answered query {key[1]} in an earlier row"
                )
            seen_worker_query.add(key)
            accepted.append(row)
        except _Reject as why:
            rejects.append(
                {
                    "file": str(rec.file),
                    "row": rec.line,
                    "reason": str(why),
                    "superseded_by": why.superseded_by,
                    "raw": rec.raw_json(),
                }
            )
    answers = pd.DataFrame(accepted, columns=list(ANSWER_TABLE_COLUMNS))
    answers = answers.astype(
        {"row": "int64", "query_id": "int64", "pref_a": "float64", "pref_b": "float64"}
    )
    answers["work_time_s"] = answers["work_time_s"].astype("float64")
    return ImportResult(
        labels=aggregate_answers(answers, aggregate),
        answers=answers,
        rejects=pd.DataFrame(rejects, columns=list(REJECT_COLUMNS)).astype({"row": "int64"}),
        n_rows=len(records),
    )


def _check_row(
    rec: Record,
    row: dict[str, str],
    known: set[int],
    task: str,
    published: Published,
    marked_elsewhere: str,
) -> dict[str, Any]:
    """One accepted answer from a record, or :class:`_Reject` with the reason."""
    status = row["AssignmentStatus"].strip()
    if status == STATUS_REJECTED:
        raise _Reject("assignment was rejected on MTurk (AssignmentStatus = Rejected)")
    if status not in STATUSES:
        raise _Reject(f"AssignmentStatus {status[:40]!r} is not one of {', '.join(STATUSES)}")
    if mark := reject_mark(row):
        raise _Reject(f"the requester marked this assignment Reject ({mark[:60]!r})")
    if marked_elsewhere:
        raise _Reject(marked_elsewhere)
    assignment = row["AssignmentId"].strip()
    if not assignment:
        raise _Reject("empty AssignmentId")
    worker = row["WorkerId"].strip()
    if not worker:
        raise _Reject("empty WorkerId")
    qid = _query_id(row["Input.query_id"])
    if qid not in known:
        raise _Reject(f"query_id {qid} is not in the queries")
    row_task = row["Input.task"].strip()
    if row_task != task:
        raise _Reject(f"Input.task {row_task[:40]!r} is not {task!r}")
    if why := published.problem(row, qid, task):
        raise _Reject(why)
    choice = _answer(row)
    pref_a, pref_b = CHOICE_LABELS[choice]
    return {
        "file": str(rec.file),
        "row": rec.line,
        "HITId": row.get("HITId", "").strip(),
        "AssignmentId": assignment,
        "WorkerId": worker,
        "query_id": qid,
        "choice": choice,
        "pref_a": pref_a,
        "pref_b": pref_b,
        "work_time_s": _work_time(row.get(WORK_TIME_COLUMN, "")),
    }


# --- Aggregation --------------------------------------------------------------------------


def aggregate_choices(choices: Iterable[Choice], how: Aggregate) -> tuple[float, float]:
    """One ``(pref_a, pref_b)`` label from the answers of one query.

    - ``majority``: the label of the most frequent answer. A tie for the most votes (left vs
      right, or any other) gives (0.5, 0.5): the workers did not agree on a preference.
    - ``mean``: the mean of the answers' label vectors, not_comparable answers left out (they
      carry no preference) unless every answer is not_comparable, which gives (0, 0). The result
      may be fractional (a soft label, e.g. (2/3, 1/3)).

    Raises:
        ValueError: no answers, or an unknown ``how``.
    """
    cs = list(choices)
    if not cs:
        raise ValueError("no answers to aggregate")
    if how == "majority":
        counts = {c: cs.count(c) for c in CHOICES}
        top = max(counts.values())
        winners = [c for c in CHOICES if counts[c] == top]
        return CHOICE_LABELS[winners[0]] if len(winners) == 1 else CHOICE_LABELS["cant_tell"]
    if how == "mean":
        useful = [c for c in cs if c != "not_comparable"]
        if not useful:
            return CHOICE_LABELS["not_comparable"]
        v = np.mean([CHOICE_LABELS[c] for c in useful], axis=0)
        return float(v[0]), float(v[1])
    raise ValueError(f"aggregate = {how!r}: must be 'majority' or 'mean'")


def aggregate_answers(answers: pd.DataFrame, how: Aggregate = "majority") -> pd.DataFrame:
    """One label per query from a table of accepted answers (columns query_id, choice).

    Returns:
        Columns :data:`~prefpipe.human.answers.HUMAN_LABEL_COLUMNS`, sorted by query id,
        source ``"human"``.
    """
    if how not in ("majority", "mean"):
        raise ValueError(f"aggregate = {how!r}: must be 'majority' or 'mean'")
    rows = [
        {
            "query_id": int(qid),
            **dict(zip(("pref_a", "pref_b"), aggregate_choices(group["choice"], how), strict=True)),
            "source": "human",
            "n_answers": len(group),
        }
        for qid, group in answers.groupby("query_id", sort=True)
    ]
    out = pd.DataFrame(rows, columns=list(HUMAN_LABEL_COLUMNS))
    return out.astype(
        {"query_id": "int64", "pref_a": "float64", "pref_b": "float64", "n_answers": "int64"}
    )
