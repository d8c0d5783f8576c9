"""Which row of an assignment counts when the same AssignmentId is read more than once.

MTurk's batch results can be downloaded again after the requester approved or rejected work, so
``data/human/<task>/`` may hold two downloads of one batch: the same AssignmentId, first
Submitted, later Rejected. The newest status must win, whichever file sorts first. For the rows
of one AssignmentId (rows with a wrong field count or an empty AssignmentId take no part):

1. All rows agree on AssignmentStatus and on the times (a re-download that changed nothing, or a
   copied line): the first row read is used, the others are rejected as its duplicates.
2. Otherwise the newest row is used: the one with the latest of SubmitTime / ApprovalTime /
   RejectionTime (compared when every row has one), then the file modified last. The others are
   rejected as superseded by it; the rejects table names the row that superseded each and the
   rule that decided between the two (a later time, or, with equal or missing times, a file
   modified later).
3. When neither tells (equal times, equal modification times, or one file), every row of the
   assignment is rejected: an answer whose status is unknown is not used.

A requester's ``Reject`` mark in any row of the assignment also rejects the row that is used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime

from prefpipe.human.answers import ANSWER_COLUMNS, REJECT_MARK_COLUMN, TIME_COLUMNS
from prefpipe.human.batch import Record, parse_time


@dataclass(frozen=True)
class Verdict:
    """Why a row of a repeated assignment is not used."""

    reason: str
    superseded_by: str = ""
    """``file line N`` of the row used instead, or empty."""


@dataclass(frozen=True)
class Resolution:
    """The outcome for every repeated assignment of an import."""

    not_used: dict[int, Verdict]
    """Record index -> why that row is not used."""
    marked: dict[int, str]
    """Record index of a used row -> the Reject mark found in another row of its assignment."""


def reject_mark(row: dict[str, str]) -> str:
    """The requester's text in the ``Reject`` column, stripped (empty when not rejected)."""
    return row.get(REJECT_MARK_COLUMN, "").strip()


def _state(row: dict[str, str]) -> tuple[str, ...]:
    return (row["AssignmentStatus"].strip(), *(row.get(c, "").strip() for c in TIME_COLUMNS))


def _latest(row: dict[str, str]) -> datetime | None:
    times = [t for c in TIME_COLUMNS if (t := parse_time(row.get(c, ""))) is not None]
    return max(times) if times else None


def _newest(records: Sequence[Record], idx: list[int]) -> tuple[int | None, bool]:
    """The newest row of ``idx`` (None when nothing tells), and whether the times were
    compared (every row has one)."""
    rows = {i: records[i].row or {} for i in idx}
    cands = list(idx)
    latest = {i: _latest(rows[i]) for i in cands}
    timed = all(t is not None for t in latest.values())
    if timed:
        top = max(t for t in latest.values() if t is not None)
        cands = [i for i in cands if latest[i] == top]
        if len(cands) == 1:
            return cands[0], timed
    top_ns = max(records[i].mtime_ns for i in cands)
    cands = [i for i in cands if records[i].mtime_ns == top_ns]
    return (cands[0] if len(cands) == 1 else None), timed


def _latest_named(row: dict[str, str]) -> tuple[datetime, str] | None:
    """The latest time of a row and its column (the first such column on a tie)."""
    named = [(t, c) for c in TIME_COLUMNS if (t := parse_time(row.get(c, ""))) is not None]
    if not named:
        return None
    top = max(t for t, _ in named)
    return next((t, c) for t, c in named if t == top)


def _why_newer(records: Sequence[Record], used: int, i: int, timed: bool) -> str:
    """The rule that put row ``used`` above row ``i``: the later time, else the later file."""
    t_used = _latest_named(records[used].row or {})
    t_i = _latest_named(records[i].row or {})
    if timed and t_used is not None and t_i is not None:
        if t_used[0] > t_i[0]:
            return (
                f"its {t_used[1]} {t_used[0].isoformat()} is later than this row's {t_i[1]} "
                f"{t_i[0].isoformat()}"
            )
        return (
            f"both rows' latest time is {t_i[0].isoformat()}; its file was modified after this "
            "row's file"
        )
    return "not every row of the assignment has a time; its file was modified after this row's"


def resolve_assignments(records: Sequence[Record]) -> Resolution:
    """Picks the one row used for every AssignmentId that occurs more than once (see above)."""
    groups: dict[str, list[int]] = {}
    for i, rec in enumerate(records):
        row = rec.row
        if row is not None and (aid := row["AssignmentId"].strip()):
            groups.setdefault(aid, []).append(i)
    not_used: dict[int, Verdict] = {}
    marked: dict[int, str] = {}
    for aid, idx in groups.items():
        if len(idx) < 2:
            continue
        rows = {i: records[i].row or {} for i in idx}
        if len({_state(rows[i]) for i in idx}) == 1:
            used: int | None = idx[0]
            where = records[idx[0]].where
            for i in idx[1:]:
                differs = any(
                    rows[i].get(c, "").strip() != rows[idx[0]].get(c, "").strip()
                    for c in ANSWER_COLUMNS
                )
                not_used[i] = Verdict(
                    f"AssignmentId {aid[:60]!r} appeared in an earlier row ({where}) with the "
                    "same status; the earlier is used"
                    + ("; this row's answer differs from it" if differs else ""),
                    where,
                )
        else:
            used, timed = _newest(records, idx)
            if used is None:
                seen = ", ".join(
                    f"{rows[i]['AssignmentStatus'].strip()!r} in {records[i].where}" for i in idx
                )
                for i in idx:
                    not_used[i] = Verdict(
                        f"AssignmentId {aid[:60]!r} has conflicting statuses ({seen}) and neither "
                        "the times nor the files' modification times tell which is newer; none "
                        "is used"
                    )
            else:
                status = rows[used]["AssignmentStatus"].strip()
                for i in idx:
                    if i != used:
                        why = _why_newer(records, used, i, timed)
                        not_used[i] = Verdict(
                            f"superseded by {records[used].where} (AssignmentStatus "
                            f"{status[:40]!r}; {why})",
                            records[used].where,
                        )
        if used is not None:
            marks = [(i, reject_mark(rows[i])) for i in idx if i != used and reject_mark(rows[i])]
            if marks:
                i, text = marks[0]
                marked[used] = (
                    f"the requester marked this assignment Reject in {records[i].where} "
                    f"({text[:60]!r})"
                )
    return Resolution(not_used, marked)
