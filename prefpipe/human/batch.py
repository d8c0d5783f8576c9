"""Reading answers CSVs: which files a folder holds, their records, their answer and time cells.

A folder of answers (``data/human/<task>/``) is read whole or not at all: every file in it is
either an answers CSV (``*.csv``, any case) or named in one error, so a batch saved as
``batch.csv.txt`` is never skipped without a word. Only the git placeholders ``.gitkeep`` and
``.gitignore`` are passed over.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path
from typing import Any

from prefpipe.data import DataError
from prefpipe.human.answers import ANSWER_COLUMNS, REQUIRED_COLUMNS, Choice, normalize_choice

IGNORED_FILES = frozenset({".gitkeep", ".gitignore"})
"""Files of an answers folder that are not answers and are passed over."""


def answer_files(folder: Path) -> list[Path]:
    """The answers CSVs in ``folder``, sorted by name (the order that decides duplicates).

    Returns an empty list when ``folder`` does not exist.

    Raises:
        DataError: the folder holds anything else (a ``.txt``, an ``.xlsx``, a sub-folder):
            one message naming every such file and why it is not read.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    files: list[Path] = []
    refused: list[str] = []
    for p in sorted(folder.iterdir()):
        if p.name in IGNORED_FILES:
            continue
        if p.is_dir():
            refused.append(f"{p.name} (a folder: answers are read only from files in {folder})")
        elif not p.is_file():
            refused.append(f"{p.name} (not a regular file)")
        elif p.suffix.lower() != ".csv":
            hint = (
                f"saved with the extension {''.join(p.suffixes[-2:])!r}; rename it to "
                f"{p.name.removesuffix(p.suffix)!r} if it is an answers CSV"
                if p.name.lower().removesuffix(p.suffix.lower()).endswith(".csv")
                else "not a .csv file"
            )
            refused.append(f"{p.name} ({hint})")
        else:
            files.append(p)
    if refused:
        raise DataError(
            f"{folder}: {len(refused)} file(s) here would not be read: {'; '.join(refused)}. "
            "Rename each to *.csv if it holds answers, or move it out of the folder."
        )
    return files


@dataclass(frozen=True)
class Record:
    """One data row of an answers CSV, where it came from and its raw fields."""

    file: Path
    line: int
    """Line in the file where the record starts (the header is line 1)."""
    fields: tuple[str, ...]
    header: tuple[str, ...]
    mtime_ns: int
    """The file's modification time: the last tie-break between two downloads of a batch."""

    @property
    def row(self) -> dict[str, str] | None:
        """The fields by column name, or None when the row's field count is not the header's."""
        if len(self.fields) != len(self.header):
            return None
        return dict(zip(self.header, self.fields, strict=True))

    @property
    def where(self) -> str:
        return f"{self.file} line {self.line}"

    def raw_json(self) -> str:
        """The row's values as JSON (a list when the row is ragged), for the rejects table."""
        row = self.row
        raw: Any = row if row is not None else list(self.fields)
        return json.dumps(raw, ensure_ascii=False)


def read_answers_csv(path: Path) -> list[Record]:
    """The records of one answers CSV; blank lines are not records.

    Raises:
        DataError: the file is unreadable, not UTF-8, binary, not CSV, has no header, a column
            twice, or lacks a required column (the message names the file and the column).
    """
    try:
        data = path.read_bytes()
        mtime_ns = path.stat().st_mtime_ns
    except OSError as err:
        raise DataError(f"{path}: cannot read ({err.strerror or err})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise DataError(f"{path}: not a UTF-8 CSV file (byte {err.start})") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    rows: list[tuple[int, list[str]]] = []
    header: tuple[str, ...] | None = None
    line = 1
    try:
        for fields in reader:
            start, line = line, reader.line_num + 1
            if not fields:
                continue
            if header is None:
                header = tuple(h.strip() for h in fields)
            else:
                rows.append((start, fields))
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
    return [Record(path, n, tuple(f), header, mtime_ns) for n, f in rows]


# --- Cells --------------------------------------------------------------------------------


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


_US_ZONES = {"UTC": 0, "GMT": 0, "PST": -8, "PDT": -7, "MST": -7, "MDT": -6, "CST": -6}
_US_ZONES |= {"CDT": -5, "EST": -5, "EDT": -4}


def parse_time(text: str) -> datetime | None:
    """An MTurk timestamp (``Wed Jan 15 10:12:02 PST 2025``) or ISO 8601 time (the local
    page's), timezone-aware; None when empty or in neither form."""
    t = text.strip()
    if not t:
        return None
    try:
        dt = datetime.fromisoformat(t)
    except ValueError:
        parts = t.split()
        if len(parts) != 6 or parts[4] not in _US_ZONES:
            return None
        try:
            dt = datetime.strptime(" ".join([*parts[:4], parts[5]]), "%a %b %d %H:%M:%S %Y")
        except ValueError:
            return None
        return dt.replace(tzinfo=timezone(timedelta(hours=_US_ZONES[parts[4]])))
    return dt if dt.tzinfo is not None else dt.replace(tzinfo=UTC)
