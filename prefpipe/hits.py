"""What goes to Amazon MTurk: the HIT input CSV of one round and the HIT's HTML template.

MTurk makes one HIT per row of the input CSV and fills the template's ``${column}`` placeholders
from that row. Our rows carry the query id, the task and the URLs of the query's two clips
(segment a on the left, segment b on the right); the template asks for one answer, ``choice``,
which :mod:`prefpipe.mturk` reads back from the batch-results CSV.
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
from prefpipe.io import atomic_path

Side = Literal["a", "b"]
"""Which segment of a query: a (shown left) or b (shown right)."""
SIDES: tuple[Side, Side] = ("a", "b")

HIT_INPUT_COLUMNS = ("query_id", "task", "video_left_url", "video_right_url")
"""Columns of the HIT input CSV; MTurk returns them as ``Input.<column>``."""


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


# MTurk substitutes ${...} in the template it is given; jinja2 leaves "${" alone, and
# autoescape escapes what we insert. Keep "{#" out of this text: it opens a jinja2 comment.
_TEMPLATE = """\
<!-- prefpipe HIT template: MTurk fills ${query_id}, ${task}, ${video_left_url}, ${video_right_url}
     from the HIT input CSV. -->
<script src="https://assets.crowd.aws/crowd-html-elements.js"></script>
<style>
  .clips { display: flex; gap: 16px; justify-content: center; }
  .clip { text-align: center; }
  .clip video { max-width: 100%; width: 420px; background: #000; }
  .instructions { max-width: 880px; margin: 0 auto 12px; white-space: pre-line; }
  .error { color: #b00020; font-weight: bold; }
</style>
<crowd-form>
  <div class="instructions">
    <h2>Which robot behaviour do you prefer?</h2>
    <p>{{ instructions }}</p>
  </div>
  <div class="clips">
    <div class="clip">
      <h3>Left</h3>
      <video src="${video_left_url}" controls autoplay muted loop playsinline></video>
    </div>
    <div class="clip">
      <h3>Right</h3>
      <video src="${video_right_url}" controls autoplay muted loop playsinline></video>
    </div>
  </div>
  <p>Your answer:</p>
  <crowd-radio-group name="choice" required>
    {%- for value, label in choices %}
    <crowd-radio-button name="{{ value }}" value="{{ value }}">{{ label }}</crowd-radio-button>
    {%- endfor %}
  </crowd-radio-group>
  <p id="choice-error" class="error" hidden>Please choose one answer before submitting.</p>
</crowd-form>
<script>
  // crowd-radio-group has no built-in "required": block submission until one button is chosen.
  document.querySelector("crowd-form").onsubmit = function (event) {
    var chosen = Array.prototype.some.call(
      document.querySelectorAll("crowd-radio-button"),
      function (button) { return button.checked; }
    );
    if (!chosen) {
      event.preventDefault();
      document.getElementById("choice-error").hidden = false;
    }
  };
</script>
"""

HIT_CHOICES = (
    ("left", "Left is better"),
    ("right", "Right is better"),
    ("cant_tell", "Can't tell (equally good)"),
    ("not_comparable", "Not comparable"),
)
"""Radio buttons of the HIT: answer value (read by :mod:`prefpipe.mturk`) and label."""


def render_hit_template(instructions: str) -> str:
    """The HIT template's HTML, with ``instructions`` escaped (MTurk placeholders kept).

    Dollar signs in the instructions become ``&#36;`` so that MTurk does not read a
    ``${...}`` in them as a placeholder.
    """
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    text = markupsafe.Markup(str(markupsafe.escape(instructions)).replace("$", "&#36;"))
    return env.from_string(_TEMPLATE).render(instructions=text, choices=HIT_CHOICES)


def write_hit_template(path: Path, instructions: str) -> None:
    """Writes the HIT's HTML template (paste it into the MTurk project's design layout)."""
    html = render_hit_template(instructions)
    with atomic_path(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
