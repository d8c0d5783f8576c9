"""The local labelling page's answer store: one CSV, appended to durably, read back on start.

Every answer is one row in the columns of an MTurk batch-results CSV
(:data:`~prefpipe.human.answers.PAGE_CSV_COLUMNS`), so :func:`prefpipe.human.mturk.import_answers`
reads the file unchanged. A row is on disk (flushed and fsynced) before the page moves on; on
start the store reads the file back and skips what each worker already answered, so a restart
loses no answer and asks nothing twice.
"""

from __future__ import annotations

import csv
import io
import os
import re
import threading
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from urllib.parse import quote

from prefpipe.data import DataError
from prefpipe.human.answers import PAGE_CSV_COLUMNS, STATUS_SUBMITTED, Choice
from prefpipe.human.hits import Side, clip_filename


def page_clip_url(task: str, query_id: int, side: Side) -> str:
    """The page's URL of one clip (served from its clips folder)."""
    return "/clips/" + quote(clip_filename(task, query_id, side))


_PAGE_HIT_ID = re.compile(r"local-(?P<task>.+)-r(?P<round>\d+)-q(?P<query>\d+)")


def page_hit_id(task: str, round: int, query_id: int) -> str:
    """The ``HITId`` of an answer given on the page: ``local-<task>-r<round>-q<query_id>``, so
    the import knows which round the page served."""
    return f"local-{task}-r{int(round)}-q{int(query_id):05d}"


def parse_page_hit_id(hit_id: str) -> tuple[str, int, int] | None:
    """``(task, round, query_id)`` of a :func:`page_hit_id`, or None for any other HITId."""
    m = _PAGE_HIT_ID.fullmatch(hit_id)
    return (m["task"], int(m["round"]), int(m["query"])) if m else None


@dataclass
class AnswerStore:
    """The round being labelled and who answered what; safe to share between request threads."""

    task: str
    round: int
    query_ids: tuple[int, ...]
    out_csv: Path
    answered: dict[str, set[int]] = field(default_factory=dict)
    """Worker -> query ids they answered (in this task, any round)."""
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def load(self) -> None:
        """Reads back the answers already in ``out_csv`` (a restart resumes from them).

        Raises:
            DataError: the file exists with other columns (appending would corrupt it).
        """
        if not self.out_csv.exists() or self.out_csv.stat().st_size == 0:
            return
        try:
            text = self.out_csv.read_text(encoding="utf-8-sig")
            rows = list(csv.reader(io.StringIO(text, newline="")))
        except (UnicodeDecodeError, csv.Error) as err:
            raise DataError(f"{self.out_csv}: not a readable answers CSV ({err})") from None
        header = tuple(rows[0]) if rows else ()
        if header != PAGE_CSV_COLUMNS:
            raise DataError(
                f"{self.out_csv}: header {list(header)[:4]}... is not the labelling page's "
                f"columns {list(PAGE_CSV_COLUMNS)[:4]}...; use another out_csv"
            )
        col = {c: i for i, c in enumerate(header)}
        for r in rows[1:]:
            if len(r) != len(header) or r[col["Input.task"]] != self.task:
                continue  # the importer rejects such rows with a reason
            try:
                qid = int(r[col["Input.query_id"]])
            except ValueError:
                continue
            self.answered.setdefault(r[col["WorkerId"]], set()).add(qid)

    def next_query(self, worker: str) -> int | None:
        """The first query of the round ``worker`` has not answered, or None when all are."""
        done = self.answered.get(worker, set())
        return next((q for q in self.query_ids if q not in done), None)

    def n_answered(self, worker: str) -> int:
        """How many queries of the round ``worker`` answered."""
        return len(self.answered.get(worker, set()) & set(self.query_ids))

    def record(self, worker: str, query_id: int, choice: Choice, work_time_s: int) -> bool:
        """Appends one answer to ``out_csv`` durably; False if the worker already answered."""
        with self.lock:
            done = self.answered.setdefault(worker, set())
            if query_id in done:
                return False
            row = [
                page_hit_id(self.task, self.round, query_id),
                uuid.uuid4().hex,
                worker,
                STATUS_SUBMITTED,
                datetime.now(UTC).isoformat(timespec="seconds"),
                str(int(work_time_s)),
                str(query_id),
                self.task,
                page_clip_url(self.task, query_id, "a"),
                page_clip_url(self.task, query_id, "b"),
                choice,
            ]
            _append_row(self.out_csv, row)
            done.add(query_id)
            return True


def _append_row(path: Path, row: Sequence[str]) -> None:
    """Appends a CSV row (the header first if the file is new), flushed and fsynced."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    new = not path.exists() or path.stat().st_size == 0
    if new:
        path.parent.mkdir(parents=True, exist_ok=True)
        w.writerow(PAGE_CSV_COLUMNS)
    w.writerow(row)
    with open(path, "a+b") as f:
        if not new:  # a crash mid-line must not glue the next answer onto it
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")
        f.write(buf.getvalue().encode("utf-8"))
        f.flush()
        os.fsync(f.fileno())
    if new:  # the new file's directory entry must survive a crash too
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
