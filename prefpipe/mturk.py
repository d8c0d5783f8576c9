"""Import of human answers: Amazon MTurk batch-results CSVs and the local labelling page's CSV.

Both files have the columns of an MTurk batch-results CSV (the local page writes the same ones,
see :mod:`prefpipe.label_server`). Read: ``AssignmentId``, ``WorkerId``, ``AssignmentStatus``,
``Input.query_id``, ``Input.task`` and the answer, either the per-field ``Answer.choice``
(``left`` / ``right`` / ``cant_tell`` / ``not_comparable``) or the JSON ``Answer.taskAnswers`` of
crowd-html-elements; ``HITId`` and ``WorkTimeInSeconds`` are kept when present. Every other
column is ignored.

Every data row is either accepted as one answer or written to the rejects table with its file,
line and reason, so nothing is lost silently (accepted + rejected == input rows; blank lines are
not rows). A row is rejected when:

- it has a different number of fields than the header;
- its assignment was rejected on MTurk (``AssignmentStatus == Rejected``) or the status is not
  one of Submitted / Approved / Rejected;
- its ``AssignmentId`` or ``WorkerId`` is empty;
- its ``AssignmentId`` was seen before (in an earlier row or earlier file): the later is rejected;
- its query id is not an integer or not in the query table;
- its ``Input.task`` is not the task being imported;
- its answer is empty, unknown or unparseable;
- its worker already answered the same query in an accepted row: the later answer is rejected.

A file-level problem (not UTF-8 text, not CSV, no header, a required column missing) stops the
import with one :class:`~prefpipe.data.DataError` naming the file and the column: a wrong file is
a mistake to fix, not rows to reject.

The answers of one query are then aggregated into one label (:func:`aggregate_answers`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from prefpipe.data import DataError

Choice = Literal["left", "right", "cant_tell", "not_comparable"]
Aggregate = Literal["majority", "mean"]

CHOICES: tuple[Choice, ...] = ("left", "right", "cant_tell", "not_comparable")
"""Answer values, in the order of the HIT's buttons. Left is segment a, right is segment b."""

CHOICE_LABELS: dict[Choice, tuple[float, float]] = {
    "left": (1.0, 0.0),
    "right": (0.0, 1.0),
    "cant_tell": (0.5, 0.5),
    "not_comparable": (0.0, 0.0),
}
"""``(pref_a, pref_b)`` of each answer (paper, Sec. IV)."""

STATUS_ACCEPTED = ("Submitted", "Approved")
STATUS_REJECTED = "Rejected"

REQUIRED_COLUMNS = (
    "AssignmentId",
    "WorkerId",
    "AssignmentStatus",
    "Input.query_id",
    "Input.task",
)
"""Columns every answers CSV must have, plus one of :data:`ANSWER_COLUMNS`."""
ANSWER_COLUMNS = ("Answer.choice", "Answer.taskAnswers")

ANSWER_TABLE_COLUMNS = (
    "file",
    "row",
    "HITId",
    "AssignmentId",
    "WorkerId",
    "query_id",
    "choice",
    "pref_a",
    "pref_b",
    "work_time_s",
)
REJECT_COLUMNS = ("file", "row", "reason", "raw")
HUMAN_LABEL_COLUMNS = ("query_id", "pref_a", "pref_b", "source", "n_answers")


@dataclass(frozen=True)
class ImportResult:
    """What an import gives: one label per answered query, every accepted answer, every reject."""

    labels: pd.DataFrame
    """One row per answered query, sorted by query id: query_id (int), pref_a, pref_b (float),
    source (``"human"``), n_answers (int; not_comparable answers included)."""
    answers: pd.DataFrame
    """One row per accepted answer, in input order, columns :data:`ANSWER_TABLE_COLUMNS`
    (file, row, HITId, AssignmentId, WorkerId, query_id, choice, pref_a, pref_b, work_time_s);
    the input of per-worker and inter-annotator agreement."""
    rejects: pd.DataFrame
    """One row per rejected input row, columns file, row (line in the file where the record
    starts; the header is line 1), reason, raw (the row's values as JSON)."""
    n_rows: int
    """Data rows read from all files (blank lines are not rows)."""

    def __post_init__(self) -> None:
        if len(self.answers) + len(self.rejects) != self.n_rows:
            raise AssertionError(
                f"{len(self.answers)} accepted + {len(self.rejects)} rejected != {self.n_rows} rows"
            )


class _Reject(Exception):
    """One input row is rejected; the message is the reason."""


# --- Reading ------------------------------------------------------------------------------


def _read_csv(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header and ``(line, fields)`` records of a CSV file; blank lines skipped.

    Raises:
        DataError: the file is unreadable, not UTF-8, binary, not CSV or has no header.
    """
    try:
        data = path.read_bytes()
    except OSError as err:
        raise DataError(f"{path}: cannot read ({err.strerror or err})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise DataError(f"{path}: not a UTF-8 CSV file (byte {err.start})") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    records: list[tuple[int, list[str]]] = []
    header: list[str] | None = None
    line = 1
    try:
        for fields in reader:
            start, line = line, reader.line_num + 1
            if not fields:
                continue
            if header is None:
                header = [h.strip() for h in fields]
            else:
                records.append((start, fields))
    except csv.Error as err:
        raise DataError(f"{path}: line {reader.line_num}: not a valid CSV ({err})") from None
    if header is None:
        raise DataError(f"{path}: empty file, no CSV header")
    if any("\x00" in h for h in header):
        raise DataError(f"{path}: not a CSV file (NUL bytes in the header: binary or UTF-16?)")
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise DataError(f"{path}: column {dupes[0]!r} appears more than once in the header")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise DataError(
            f"{path}: missing column {missing[0]!r} (is it an MTurk batch-results CSV, "
            "comma-separated?)"
        )
    if not any(c in header for c in ANSWER_COLUMNS):
        raise DataError(f"{path}: missing column {ANSWER_COLUMNS[0]!r} (or {ANSWER_COLUMNS[1]!r})")
    return header, records


# --- Answers ------------------------------------------------------------------------------


def normalize_choice(value: str) -> Choice:
    """``left`` / ``right`` / ``cant_tell`` / ``not_comparable`` from an answer string.

    Case, surrounding space, apostrophes and ``-`` / space for ``_`` are forgiven ("Can't tell").

    Raises:
        ValueError: an empty or unknown answer.
    """
    v = value.strip().lower().replace("'", "").replace("\u2019", "").replace("-", "_")
    v = "_".join(v.split())
    if not v:
        raise ValueError("empty answer")
    for c in CHOICES:
        if v == c:
            return c
    raise ValueError(f"unknown answer {value[:40]!r}; expected one of {', '.join(CHOICES)}")


def _checked(value: Any) -> bool:
    """Whether a crowd-radio-button's output says it was chosen: ``true``, ``{"left": true}``
    or ``{"on": true}``."""
    if value is True:
        return True
    return isinstance(value, dict) and any(v is True for v in value.values())


def parse_task_answers(text: str) -> Choice:
    """The choice in a crowd-html-elements ``Answer.taskAnswers`` JSON cell.

    Accepted forms (a list with one dict, or the dict itself):
    ``[{"choice": "left"}]``, ``[{"choice": {"left": true, "right": false, ...}}]`` and the
    per-button output of a crowd-radio-group, ``[{"left": {"left": true}, "right": {"right":
    false}, ...}]``.

    Raises:
        ValueError: empty, not JSON, or not exactly one choice.
    """
    if not text.strip():
        raise ValueError("empty answer")
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError):
        raise ValueError(f"Answer.taskAnswers is not JSON: {text[:40]!r}") from None
    if isinstance(obj, list):
        if len(obj) != 1:
            raise ValueError(f"Answer.taskAnswers holds {len(obj)} answers, expected 1")
        obj = obj[0]
    if not isinstance(obj, dict):
        raise ValueError("Answer.taskAnswers is not a JSON object")
    if "choice" in obj:
        value = obj["choice"]
        if isinstance(value, str):
            return normalize_choice(value)
        if isinstance(value, dict):
            picked = [str(k) for k, v in value.items() if _checked(v)]
        else:
            raise ValueError("Answer.taskAnswers 'choice' is neither a string nor an object")
    else:
        picked = [str(k) for k, v in obj.items() if _checked(v)]
    if len(picked) != 1:
        raise ValueError(f"Answer.taskAnswers has {len(picked)} chosen options, expected 1")
    return normalize_choice(picked[0])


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
    try:
        t = float(value)
    except ValueError:
        return math.nan
    return t if math.isfinite(t) else math.nan


# --- Import -------------------------------------------------------------------------------


def import_answers(
    paths: Sequence[Path],
    queries: pd.DataFrame,
    task: str,
    aggregate: Aggregate = "majority",
) -> ImportResult:
    """Reads answer CSVs, checks every row, and aggregates the accepted answers per query.

    Args:
        paths: MTurk batch-results CSVs or local labelling page CSVs; read in this order, which
            decides which of two duplicates is "the later" (the pipeline passes them sorted).
        queries: the query table (needs column query_id).
        task: the task name; rows whose ``Input.task`` differs are rejected.
        aggregate: how several answers of one query become one label
            (:func:`aggregate_answers`).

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
    accepted: list[dict[str, Any]] = []
    rejects: list[dict[str, Any]] = []
    seen_assignments: set[str] = set()
    seen_worker_query: set[tuple[str, int]] = set()
    n_rows = 0
    for path in (Path(p) for p in paths):
        header, records = _read_csv(path)
        for line, fields in records:
            n_rows += 1
            try:
                row = _check_row(path, line, header, fields, known, task, seen_assignments)
                key = (row["WorkerId"], row["query_id"])
                if key in seen_worker_query:
                    raise _Reject(
                        f"worker {key[0]!r} already answered query {key[1]} in an earlier row"
                    )
                seen_worker_query.add(key)
                accepted.append(row)
            except _Reject as why:
                raw: Any = (
                    dict(zip(header, fields, strict=True)) if len(fields) == len(header) else fields
                )
                rejects.append(
                    {
                        "file": str(path),
                        "row": line,
                        "reason": str(why),
                        "raw": json.dumps(raw, ensure_ascii=False),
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
        n_rows=n_rows,
    )


def _check_row(
    path: Path,
    line: int,
    header: list[str],
    fields: list[str],
    known: set[int],
    task: str,
    seen_assignments: set[str],
) -> dict[str, Any]:
    """One accepted answer from a record, or :class:`_Reject` with the reason."""
    if len(fields) != len(header):
        raise _Reject(f"row has {len(fields)} fields, the header has {len(header)}")
    row = dict(zip(header, fields, strict=True))
    status = row["AssignmentStatus"].strip()
    if status == STATUS_REJECTED:
        raise _Reject("assignment was rejected on MTurk (AssignmentStatus = Rejected)")
    if status not in STATUS_ACCEPTED:
        raise _Reject(
            f"AssignmentStatus {status[:40]!r} is not one of Submitted, Approved, Rejected"
        )
    assignment = row["AssignmentId"].strip()
    if not assignment:
        raise _Reject("empty AssignmentId")
    if assignment in seen_assignments:
        raise _Reject(f"AssignmentId {assignment[:60]!r} appeared in an earlier row")
    seen_assignments.add(assignment)
    worker = row["WorkerId"].strip()
    if not worker:
        raise _Reject("empty WorkerId")
    qid = _query_id(row["Input.query_id"])
    if qid not in known:
        raise _Reject(f"query_id {qid} is not in the queries")
    row_task = row["Input.task"].strip()
    if row_task != task:
        raise _Reject(f"Input.task {row_task[:40]!r} is not {task!r}")
    choice = _answer(row)
    pref_a, pref_b = CHOICE_LABELS[choice]
    return {
        "file": str(path),
        "row": line,
        "HITId": row.get("HITId", "").strip(),
        "AssignmentId": assignment,
        "WorkerId": worker,
        "query_id": qid,
        "choice": choice,
        "pref_a": pref_a,
        "pref_b": pref_b,
        "work_time_s": _work_time(row.get("WorkTimeInSeconds", "")),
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
        Columns :data:`HUMAN_LABEL_COLUMNS`, sorted by query id, source ``"human"``.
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
