"""The local labelling page: people answer one round of queries in a browser, no MTurk needed.

A small standard-library HTTP server on 127.0.0.1. ``GET /`` shows the next query the named
worker has not answered, its two clips side by side (segment a left, b right), and four buttons
(keys 1-4 or the arrow keys). ``POST /answer`` appends one row to the answers CSV at once (flush
and fsync), in the columns of an MTurk batch-results CSV (:data:`ANSWER_CSV_COLUMNS`), so
:func:`prefpipe.mturk.import_answers` reads it unchanged. On start the server reads the CSV back
and skips what each worker already answered, so a restart loses no answer and asks nothing twice.
Every string shown (task, worker name, file names) is HTML-escaped.

Run it with :func:`serve`; tests use :func:`make_server` on port 0 in a thread.
"""

from __future__ import annotations

import csv
import io
import os
import re
import threading
import time
import unicodedata
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, quote, unquote, urlsplit

import jinja2
import pandas as pd

from prefpipe.data import DataError
from prefpipe.hits import Side, clip_filename, round_queries
from prefpipe.mturk import CHOICES

ANSWER_CSV_COLUMNS = (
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
"""Columns of the answers CSV the page writes (a subset of MTurk's batch results)."""

MAX_WORKER_LEN = 100
_CLIP_NAME = re.compile(r"^[A-Za-z0-9_.-]+\.mp4$")
_MAX_BODY = 64 * 1024


@dataclass
class LabelState:
    """The round being labelled and who answered what; shared by the handler threads."""

    task: str
    round: int
    query_ids: tuple[int, ...]
    clips_dir: Path
    out_csv: Path
    answered: dict[str, set[int]] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)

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
        if header != ANSWER_CSV_COLUMNS:
            raise DataError(
                f"{self.out_csv}: header {list(header)[:4]}... is not the labelling page's "
                f"columns {list(ANSWER_CSV_COLUMNS)[:4]}...; use another out_csv"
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

    def record(self, worker: str, query_id: int, choice: str, work_time_s: int) -> bool:
        """Appends one answer to ``out_csv`` durably; False if the worker already answered."""
        with self.lock:
            done = self.answered.setdefault(worker, set())
            if query_id in done:
                return False
            row = [
                f"local-{self.task}-r{self.round}-q{query_id:05d}",
                uuid.uuid4().hex,
                worker,
                "Submitted",
                datetime.now(UTC).isoformat(timespec="seconds"),
                str(work_time_s),
                str(query_id),
                self.task,
                clip_url(self.task, query_id, "a"),
                clip_url(self.task, query_id, "b"),
                choice,
            ]
            _append_row(self.out_csv, row)
            done.add(query_id)
            return True


def clip_url(task: str, query_id: int, side: Side) -> str:
    """The page's URL of one clip (served from ``clips_dir``)."""
    return "/clips/" + quote(clip_filename(task, query_id, side))


def _append_row(path: Path, row: Sequence[str]) -> None:
    """Appends a CSV row (the header first if the file is new), flushed and fsynced."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    new = not path.exists() or path.stat().st_size == 0
    if new:
        path.parent.mkdir(parents=True, exist_ok=True)
        w.writerow(ANSWER_CSV_COLUMNS)
    w.writerow(row)
    with open(path, "a+b") as f:
        if not new:  # a crash mid-line must not glue the next answer onto it
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")
        f.write(buf.getvalue().encode("utf-8"))
        f.flush()
        os.fsync(f.fileno())


# --- Page ---------------------------------------------------------------------------------

_PAGE = """\
<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>prefpipe labelling: {{ task }}, round {{ round }}</title>
<style>
  body { font-family: system-ui, sans-serif; margin: 16px; }
  .clips { display: flex; gap: 16px; }
  .clip { flex: 1; text-align: center; }
  .clip video { width: 100%; max-width: 560px; background: #000; }
  .buttons { display: flex; gap: 8px; justify-content: center; margin: 12px 0; }
  .buttons button { font-size: 1.1em; padding: 8px 16px; }
  .error { color: #b00020; font-weight: bold; }
  .missing { color: #b00020; }
  .keys { color: #555; text-align: center; }
</style>
</head>
<body>
<h1>Which behaviour do you prefer?</h1>
<p>Task <b>{{ task }}</b>, round {{ round }}.
{%- if worker %} {{ answered }} of {{ total }} answered by {{ worker }}.{% endif %}</p>
{% if error %}<p class="error" id="error">{{ error }}</p>{% endif %}
<form id="answer-form" method="post" action="/answer">
  <p>
    <label for="worker">Your name:</label>
    <input id="worker" name="worker" value="{{ worker }}" required maxlength="{{ max_len }}"
           autocomplete="name">
    <button type="submit" id="btn-continue" formmethod="get" formaction="/">Continue</button>
  </p>
{% if done %}
  <p id="done">All queries of this round are answered. Thank you!</p>
{% else %}
  <input type="hidden" name="query_id" value="{{ query_id }}">
  <input type="hidden" name="shown_at" value="{{ shown_at }}">
  <div class="clips">
    {%- for side, url, name, exists in clips %}
    <div class="clip">
      <h2>{{ side }}</h2>
      <video id="video-{{ side|lower }}" src="{{ url }}" controls autoplay muted loop playsinline>
      </video>
      {%- if not exists %}<p class="missing">clip {{ name }} is missing</p>{% endif %}
    </div>
    {%- endfor %}
  </div>
  <div class="buttons">
    <button type="submit" name="choice" value="left" id="btn-left">Left is better</button>
    <button type="submit" name="choice" value="right" id="btn-right">Right is better</button>
    <button type="submit" name="choice" value="cant_tell" id="btn-cant-tell">Can't tell</button>
    <button type="submit" name="choice" value="not_comparable"
            id="btn-not-comparable">Not comparable</button>
  </div>
  <p class="keys">Keys: 1 or &larr; left, 2 or &rarr; right, 3 or &uarr; can't tell,
    4 or &darr; not comparable. Query {{ query_id }}.</p>
{% endif %}
</form>
<script>
  var keys = {
    "1": "btn-left", "ArrowLeft": "btn-left",
    "2": "btn-right", "ArrowRight": "btn-right",
    "3": "btn-cant-tell", "ArrowUp": "btn-cant-tell",
    "4": "btn-not-comparable", "ArrowDown": "btn-not-comparable"
  };
  document.addEventListener("keydown", function (event) {
    if (event.target && event.target.id === "worker") { return; }
    var button = document.getElementById(keys[event.key] || "");
    if (button) { event.preventDefault(); button.click(); }
  });
</script>
</body>
</html>
"""

_ENV = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
_TEMPLATE = _ENV.from_string(_PAGE)


def render_page(state: LabelState, worker: str, error: str = "") -> str:
    """The page for ``worker``: their next query, or the done message."""
    qid = state.next_query(worker) if worker else (state.query_ids[0] if state.query_ids else None)
    clips = []
    if qid is not None:
        sides: tuple[tuple[str, Side], ...] = (("Left", "a"), ("Right", "b"))
        for side, s in sides:
            name = clip_filename(state.task, qid, s)
            clips.append(
                (side, clip_url(state.task, qid, s), name, (state.clips_dir / name).is_file())
            )
    done_n = len(state.answered.get(worker, set()) & set(state.query_ids)) if worker else 0
    return _TEMPLATE.render(
        task=state.task,
        round=state.round,
        worker=worker,
        answered=done_n,
        total=len(state.query_ids),
        error=error,
        max_len=MAX_WORKER_LEN,
        done=qid is None,
        query_id=qid if qid is not None else "",
        shown_at=f"{time.time():.3f}",
        clips=clips,
    )


def _clean_worker(value: str) -> str:
    """The worker name, stripped; raises ValueError for a bad one."""
    w = value.strip()
    if not w:
        raise ValueError("enter your name first")
    if len(w) > MAX_WORKER_LEN:
        raise ValueError(f"the name is longer than {MAX_WORKER_LEN} characters")
    if any(unicodedata.category(c).startswith("C") for c in w):
        raise ValueError("the name holds control characters")
    return w


class _Handler(BaseHTTPRequestHandler):
    server: LabelServer

    def log_message(self, format: str, *args: Any) -> None:
        if not self.server.quiet:
            super().log_message(format, *args)

    def _send(
        self, status: int, body: bytes, ctype: str, headers: dict[str, str] | None = None
    ) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _html(self, status: int, text: str) -> None:
        self._send(status, text.encode("utf-8"), "text/html; charset=utf-8")

    def do_GET(self) -> None:
        url = urlsplit(self.path)
        if url.path == "/":
            worker = parse_qs(url.query).get("worker", [""])[0]
            try:
                worker = _clean_worker(worker) if worker.strip() else ""
            except ValueError as err:
                self._html(HTTPStatus.BAD_REQUEST, render_page(self.server.state, "", str(err)))
                return
            self._html(HTTPStatus.OK, render_page(self.server.state, worker))
        elif url.path.startswith("/clips/"):
            self._clip(unquote(url.path.removeprefix("/clips/")))
        else:
            self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain; charset=utf-8")

    do_HEAD = do_GET

    def _clip(self, name: str) -> None:
        path = self.server.state.clips_dir / name
        if not _CLIP_NAME.match(name) or not path.is_file():
            self._send(HTTPStatus.NOT_FOUND, b"no such clip", "text/plain; charset=utf-8")
            return
        data = path.read_bytes()
        m = re.fullmatch(r"bytes=(\d*)-(\d*)", self.headers.get("Range", "").strip())
        if m and (m[1] or m[2]) and data:
            # One byte range, so browsers can seek (Safari plays only with range support).
            n = len(data)
            start, end = (int(m[1]), int(m[2] or n - 1)) if m[1] else (n - int(m[2]), n - 1)
            start, end = max(start, 0), min(end, n - 1)
            if start > end:
                self._send(
                    HTTPStatus.REQUESTED_RANGE_NOT_SATISFIABLE,
                    b"",
                    "video/mp4",
                    {"Content-Range": f"bytes */{n}"},
                )
                return
            self._send(
                HTTPStatus.PARTIAL_CONTENT,
                data[start : end + 1],
                "video/mp4",
                {"Content-Range": f"bytes {start}-{end}/{n}", "Accept-Ranges": "bytes"},
            )
            return
        self._send(HTTPStatus.OK, data, "video/mp4", {"Accept-Ranges": "bytes"})

    def do_POST(self) -> None:
        state = self.server.state
        if urlsplit(self.path).path != "/answer":
            self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain; charset=utf-8")
            return
        try:
            length = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            length = -1
        if not 0 <= length <= _MAX_BODY:
            self._html(HTTPStatus.BAD_REQUEST, render_page(state, "", "bad request size"))
            return
        form = parse_qs(self.rfile.read(length).decode("utf-8", "replace"))
        raw_worker = form.get("worker", [""])[0]
        try:
            worker = _clean_worker(raw_worker)
            choice = form.get("choice", [""])[0]
            if choice not in CHOICES:
                raise ValueError(f"unknown answer {choice[:40]!r}")
            try:
                qid = int(form.get("query_id", [""])[0])
            except ValueError:
                raise ValueError("the form holds no query id") from None
            if qid not in state.query_ids:
                raise ValueError(f"query {qid} is not in round {state.round}")
        except ValueError as err:
            shown = raw_worker.strip() if len(raw_worker.strip()) <= MAX_WORKER_LEN else ""
            try:
                shown = _clean_worker(shown)
            except ValueError:
                shown = ""
            self._html(HTTPStatus.BAD_REQUEST, render_page(state, shown, str(err)))
            return
        try:
            shown_at = float(form.get("shown_at", [""])[0])
            work_time = max(0, round(time.time() - shown_at))
        except ValueError:
            work_time = 0
        state.record(worker, qid, choice, work_time)
        self.send_response(HTTPStatus.SEE_OTHER)
        self.send_header("Location", "/?worker=" + quote(worker))
        self.send_header("Content-Length", "0")
        self.end_headers()


class LabelServer(ThreadingHTTPServer):
    """The labelling page's HTTP server; ``state`` holds the round and the answers so far."""

    daemon_threads = True

    def __init__(self, address: tuple[str, int], state: LabelState, quiet: bool = False):
        self.state = state
        self.quiet = quiet
        super().__init__(address, _Handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host!s}:{port}/"


def make_server(
    task: str,
    round: int,
    queries: pd.DataFrame,
    clips_dir: Path,
    out_csv: Path,
    host: str = "127.0.0.1",
    port: int = 8000,
    quiet: bool = False,
) -> LabelServer:
    """Builds the server (bound, not yet serving) for one round of one task's queries.

    Args:
        task: the task name, written to every answer (the importer checks it).
        round: which round of the query table to label.
        queries: the query table (query_id, round, ...).
        clips_dir: folder with the clips (:func:`prefpipe.hits.clip_filename` names).
        out_csv: answers CSV; appended to, and read back on start.
        host: address to bind; keep 127.0.0.1 unless the page must be reached from elsewhere.
        port: TCP port; 0 picks a free one (``server.url`` tells which).
        quiet: do not log requests.

    Raises:
        DataError: the round holds no query, or out_csv has other columns.
    """
    ids = tuple(int(q) for q in round_queries(queries, round)["query_id"].to_numpy())
    state = LabelState(task, int(round), ids, Path(clips_dir), Path(out_csv))
    state.load()
    return LabelServer((host, port), state, quiet=quiet)


def serve(
    task: str,
    round: int,
    queries: pd.DataFrame,
    clips_dir: Path,
    out_csv: Path,
    host: str = "127.0.0.1",
    port: int = 8000,
) -> None:
    """Serves the labelling page until Ctrl-C; every answer is on disk when it is submitted."""
    server = make_server(task, round, queries, clips_dir, out_csv, host, port)
    print(f"labelling {task} round {round}: open {server.url}  (Ctrl-C to stop)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
