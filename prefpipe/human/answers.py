"""The answers people give, and the columns of every table that holds them: defined once here.

A query shows segment a on the left and segment b on the right. A person picks one of four
answers, and each answer is one label ``(pref_a, pref_b)`` (paper, Sec. IV): left (1, 0),
right (0, 1), can't tell (0.5, 0.5), not comparable (0, 0). The HIT template, the local
labelling page, the importer, the aggregation, the agreement and the synthetic oracle all take
the answers and labels from here.

Tables:

- an **answers CSV** (MTurk batch results, or what the local page writes): one row per
  assignment, MTurk's column names (:data:`REQUIRED_COLUMNS`, :data:`ANSWER_COLUMNS`,
  :data:`TIME_COLUMNS`, :data:`REJECT_MARK_COLUMN`; the page writes :data:`PAGE_CSV_COLUMNS`);
- the **answers table**: one row per accepted answer (:data:`ANSWER_TABLE_COLUMNS`);
- the **rejects table**: one row per input row not accepted (:data:`REJECT_COLUMNS`);
- the **human labels**: one row per answered query (:data:`HUMAN_LABEL_COLUMNS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Choice = Literal["left", "right", "cant_tell", "not_comparable"]
"""An answer's value, as the HIT template and the local page submit it."""

PREFER_A: tuple[float, float] = (1.0, 0.0)
"""Label of "left is better": segment a is preferred."""
PREFER_B: tuple[float, float] = (0.0, 1.0)
"""Label of "right is better": segment b is preferred."""
TIE: tuple[float, float] = (0.5, 0.5)
"""Label of "can't tell": both are equally good."""
NOT_COMPARABLE: tuple[float, float] = (0.0, 0.0)
"""Label of "not comparable": the pair carries no preference (it adds no loss term)."""


@dataclass(frozen=True)
class Answer:
    """One of the four answers: its value, label and how it is shown."""

    choice: Choice
    """Value submitted by the HIT and the page, and stored in the answers table."""
    label: tuple[float, float]
    """``(pref_a, pref_b)``."""
    text: str
    """Button text (HIT template and local page)."""
    keys: tuple[str, ...]
    """Keyboard keys that press the button on the local page (``KeyboardEvent.key`` names)."""

    @property
    def element_id(self) -> str:
        """HTML id of its button on the local page: ``btn-left``, ``btn-cant-tell``, ..."""
        return "btn-" + self.choice.replace("_", "-")


ANSWERS: tuple[Answer, ...] = (
    Answer("left", PREFER_A, "Left is better", ("1", "ArrowLeft")),
    Answer("right", PREFER_B, "Right is better", ("2", "ArrowRight")),
    Answer("cant_tell", TIE, "Can't tell (equally good)", ("3", "ArrowUp")),
    Answer("not_comparable", NOT_COMPARABLE, "Not comparable", ("4", "ArrowDown")),
)
"""The four answers, in the order of the buttons."""

CHOICES: tuple[Choice, ...] = tuple(a.choice for a in ANSWERS)
"""``("left", "right", "cant_tell", "not_comparable")``; also the category codes of Fleiss'
kappa, in this order."""
CHOICE_LABELS: dict[Choice, tuple[float, float]] = {a.choice: a.label for a in ANSWERS}
"""``(pref_a, pref_b)`` of each answer."""


def normalize_choice(value: str) -> Choice:
    """The answer named by ``value``: case, surrounding space, apostrophes and ``-`` / space for
    ``_`` are forgiven ("Can't tell" is ``cant_tell``).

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


def label_category(pref_a: float, pref_b: float) -> Choice:
    """The answer a (possibly soft) label stands for: the segment it prefers, or neither.

    ``pref_a > pref_b`` is left (segment a), ``<`` right, equal and positive can't tell,
    (0, 0) not comparable. The inverse of :data:`CHOICE_LABELS` on the four labels.
    """
    if pref_a > pref_b:
        return "left"
    if pref_b > pref_a:
        return "right"
    return "cant_tell" if pref_a > 0 else "not_comparable"


# --- Answers CSV (MTurk batch results, the local page's CSV) ------------------------------

STATUS_SUBMITTED = "Submitted"
STATUS_APPROVED = "Approved"
STATUS_REJECTED = "Rejected"
STATUSES = (STATUS_SUBMITTED, STATUS_APPROVED, STATUS_REJECTED)
"""MTurk's ``AssignmentStatus`` values; Submitted and Approved answers are used."""

REQUIRED_COLUMNS = ("AssignmentId", "WorkerId", "AssignmentStatus", "Input.query_id", "Input.task")
"""Columns every answers CSV must have, plus one of :data:`ANSWER_COLUMNS`."""
ANSWER_COLUMNS = ("Answer.choice", "Answer.taskAnswers")
"""Where the answer is: per field (HTML forms, the local page) or crowd-html-elements' JSON."""
TIME_COLUMNS = ("SubmitTime", "ApprovalTime", "RejectionTime")
"""MTurk's timestamps of an assignment (optional): the latest dates a row's status."""
REJECT_MARK_COLUMN = "Reject"
"""MTurk's column where the requester writes a reason to reject an assignment (optional)."""
WORK_TIME_COLUMN = "WorkTimeInSeconds"

PAGE_CSV_COLUMNS = (
    "HITId",
    "AssignmentId",
    "WorkerId",
    "AssignmentStatus",
    "SubmitTime",
    "WorkTimeInSeconds",
    "Input.query_id",
    "Input.task",
    "Input.video_left_url",
    "Input.video_right_url",
    "Answer.choice",
)
"""Columns of the CSV the local labelling page writes (a subset of MTurk's batch results)."""

# --- Tables the import produces -----------------------------------------------------------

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
"""One accepted answer: its file and line, MTurk's ids, query_id (int), choice, its label
pref_a, pref_b (float) and work_time_s (float seconds, NaN where unknown)."""
REJECT_COLUMNS = ("file", "row", "reason", "superseded_by", "raw")
"""One rejected input row: file, row (line where the record starts; the header is line 1),
reason, superseded_by (``file line N`` of the row that replaced it, else empty) and raw (the
row's values as JSON)."""
HUMAN_LABEL_COLUMNS = ("query_id", "pref_a", "pref_b", "source", "n_answers")
"""One label per answered query: query_id, pref_a, pref_b, source (``"human"``), n_answers."""
