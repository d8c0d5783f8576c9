"""What goes to Amazon MTurk: the HIT input CSV of one round and the HIT's HTML template.

MTurk makes one HIT per row of the input CSV and fills the template's ``${column}`` placeholders
from that row. Our rows carry the query id, the task and the URLs of the query's two clips
(segment a on the left, segment b on the right); the template (``templates/hit.html``) asks for
one answer, ``choice``, one of :data:`~prefpipe.human.answers.ANSWERS`, which
:mod:`prefpipe.human.mturk` reads back from the batch-results CSV.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Literal
from urllib.parse import quote

import jinja2
import markupsafe
import pandas as pd

from prefpipe.data import DataError
from prefpipe.human.answers import ANSWERS
from prefpipe.io import atomic_path

Side = Literal["a", "b"]
"""Which segment of a query: a (shown left) or b (shown right)."""
SIDES: tuple[Side, Side] = ("a", "b")

HIT_INPUT_COLUMNS = ("query_id", "task", "video_left_url", "video_right_url")
"""Columns of the HIT input CSV; MTurk returns them as ``Input.<column>``."""

TEMPLATES = jinja2.Environment(
    loader=jinja2.PackageLoader("prefpipe.human", "templates"),
    autoescape=True,
    undefined=jinja2.StrictUndefined,
    keep_trailing_newline=True,
)
"""The human package's templates (HIT layout, local labelling page), HTML-escaped."""


def clip_filename(task: str, query_id: int, side: Side) -> str:
    """File name of one query clip: ``{task}_q{query_id:05d}_{side}.mp4``."""
    if side not in ("a", "b"):
        raise ValueError(f"side = {side!r}: must be 'a' or 'b'")
    return f"{task}_q{int(query_id):05d}_{side}.mp4"


def clip_url(base_url: str, task: str, query_id: int, side: Side) -> str:
    """URL of one clip under ``base_url`` (a trailing slash is optional)."""
    name = quote(clip_filename(task, query_id, side))
    return f"{base_url.rstrip('/')}/{name}" if base_url else name


def round_queries(queries: pd.DataFrame, round: int) -> pd.DataFrame:
    """The queries of one round, sorted by query id.

    Raises:
        DataError: the table lacks a column, or the round holds no query.
    """
    for col in ("query_id", "round"):
        if col not in queries.columns:
            raise DataError(f"queries table lacks column {col!r}")
    sel = queries[queries["round"] == round].sort_values("query_id")
    if sel.empty:
        rounds = sorted({int(r) for r in queries["round"]})
        raise DataError(f"round {round} holds no query; rounds in the table: {rounds}")
    return sel


def write_hit_input_csv(
    queries: pd.DataFrame, base_url: str, task: str, round: int, path: Path
) -> int:
    """Writes the MTurk HIT input CSV for one round of queries, atomically.

    Args:
        queries: the query table (columns query_id, round, ...).
        base_url: where the clips will be served from, e.g. ``https://bucket.s3.amazonaws.com/lunar``.
        task: the task name, written to every row (checked on import).
        round: which round's queries to write.
        path: the CSV to write; columns :data:`HIT_INPUT_COLUMNS`.

    Returns:
        The number of rows (HITs) written.
    """
    sel = round_queries(queries, round)
    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(HIT_INPUT_COLUMNS)
        for qid in sel["query_id"].to_numpy():
            q = int(qid)
            w.writerow(
                [q, task, clip_url(base_url, task, q, "a"), clip_url(base_url, task, q, "b")]
            )
    return len(sel)


def render_hit_template(instructions: str) -> str:
    """The HIT template's HTML, with ``instructions`` escaped (MTurk placeholders kept).

    Dollar signs in the instructions become ``&#36;`` so that MTurk does not read a
    ``${...}`` in them as a placeholder.
    """
    text = markupsafe.Markup(str(markupsafe.escape(instructions)).replace("$", "&#36;"))
    return TEMPLATES.get_template("hit.html").render(instructions=text, answers=ANSWERS)


def write_hit_template(path: Path, instructions: str) -> None:
    """Writes the HIT's HTML template (paste it into the MTurk project's design layout)."""
    html = render_hit_template(instructions)
    with atomic_path(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
