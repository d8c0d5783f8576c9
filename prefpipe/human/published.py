"""What an export published: the HIT input CSVs of ``data/hits/<task>/``, read back on import.

``export_hits`` writes one MTurk HIT input CSV per rendered round (:func:`hit_input_name`,
columns :data:`~prefpipe.human.hits.HIT_INPUT_COLUMNS`). Those files are the record of which
queries people were shown, and with which clips: an answer counts only for a (query, round)
that they list.

- An MTurk row must answer a published query, and every ``Input.<column>`` of the published row
  must be in the batch and equal to it (the task, the two clip URLs): a batch of another round,
  of another task's export, or an edited CSV does not match.
- A row of the local labelling page (its ``HITId`` is :func:`~prefpipe.human.store.page_hit_id`,
  which names the round the page served) must answer a query published in that round, with the
  page's own clip URLs.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from prefpipe.data import DataError
from prefpipe.human.hits import HIT_INPUT_COLUMNS, SIDES
from prefpipe.human.store import page_clip_url, parse_page_hit_id

_NAME = re.compile(r"round(\d+)\.csv")


def hit_input_name(round: int) -> str:
    """File name of one round's HIT input CSV in ``data/hits/<task>/``: ``round<r>.csv``."""
    return f"round{int(round)}.csv"


@dataclass(frozen=True)
class PublishedHit:
    """One row of a HIT input CSV: a query shown to people, in one round."""

    round: int
    where: str
    """``<file> line N``, for the reasons of the rejects table."""
    inputs: Mapping[str, str]
    """HIT input column -> the value MTurk shows as ``Input.<column>``."""


@dataclass(frozen=True)
class Published:
    """Every published HIT of one task, by query id."""

    folder: Path
    hits: Mapping[int, PublishedHit] = field(default_factory=dict)

    @property
    def rounds(self) -> list[int]:
        return sorted({h.round for h in self.hits.values()})

    def _unpublished(self, query_id: int, round: int | None = None) -> str:
        if not self.hits:
            return f"{self.folder} holds no HIT input CSV (round<r>.csv): nothing was published"
        if round is not None and round not in self.rounds:
            return f"round {round} was not published in {self.folder} (rounds {self.rounds})"
        where = f"round {round}" if round is not None else f"rounds {self.rounds}"
        return f"query {query_id} was not published in {where} of {self.folder}"

    def problem(self, row: Mapping[str, str], query_id: int, task: str) -> str:
        """Why ``row`` (an answers CSV row for ``query_id``) does not answer a published HIT of
        ``task``, or an empty string when it does."""
        page = parse_page_hit_id(row.get("HITId", "").strip())
        hit = self.hits.get(query_id)
        if page is not None:  # the local page: the round it served, its own clip URLs
            page_task, page_round, page_query = page
            if (page_task, page_query) != (task, query_id):
                return (
                    f"HITId {row['HITId'].strip()[:60]!r} names task {page_task!r} query "
                    f"{page_query}, not the row's {task!r} query {query_id}"
                )
            if hit is None or hit.round != page_round:
                return "answered on the local page: " + self._unpublished(query_id, page_round)
            expected = {
                "task": task,
                **{
                    f"video_{side}_url": page_clip_url(task, query_id, s)
                    for side, s in zip(("left", "right"), SIDES, strict=True)
                },
            }
            source = "the local page's"
        else:
            if hit is None:
                return self._unpublished(query_id)
            expected = {c: v for c, v in hit.inputs.items() if c != "query_id"}
            source = f"the published ({hit.where})"
        for column, want in expected.items():
            key = f"Input.{column}"
            if key not in row:
                return f"no column {key}: the row cannot be matched with {source} {want[:80]!r}"
            got = row[key].strip()
            if got != want:
                return f"{key} {got[:80]!r} is not {source} {want[:80]!r}"
        return ""


def read_published(folder: Path) -> Published:
    """The HIT input CSVs ``round<r>.csv`` of ``folder`` (other files there are not read).

    An absent folder publishes nothing (every answer is then rejected, with that reason).

    Raises:
        DataError: a file is not a HIT input CSV (not UTF-8, other columns, a ragged row, a
            query id that is not an integer), or one query is published twice.
    """
    folder = Path(folder)
    hits: dict[int, PublishedHit] = {}
    if not folder.is_dir():
        return Published(folder, hits)
    for path in sorted(folder.iterdir()):
        m = _NAME.fullmatch(path.name)
        if not m or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8-sig")
            rows = list(csv.reader(io.StringIO(text, newline="")))
        except (OSError, UnicodeDecodeError, csv.Error) as err:
            raise DataError(f"{path}: not a readable HIT input CSV ({err})") from None
        header = tuple(rows[0]) if rows else ()
        if header != HIT_INPUT_COLUMNS:
            raise DataError(
                f"{path}: header {list(header)} is not the HIT input columns "
                f"{list(HIT_INPUT_COLUMNS)}; rerun export_hits (dvc repro)"
            )
        for line, fields in enumerate(rows[1:], start=2):
            if not fields:
                continue
            if len(fields) != len(header):
                raise DataError(f"{path}: line {line} has {len(fields)} fields, not {len(header)}")
            inputs = dict(zip(header, fields, strict=True))
            try:
                qid = int(inputs["query_id"])
            except ValueError:
                raise DataError(
                    f"{path}: line {line}: query_id {inputs['query_id'][:40]!r} is not an integer"
                ) from None
            if qid in hits:
                raise DataError(f"{path}: line {line}: query {qid} is also in {hits[qid].where}")
            hits[qid] = PublishedHit(int(m.group(1)), f"{path} line {line}", inputs)
    return Published(folder, hits)
